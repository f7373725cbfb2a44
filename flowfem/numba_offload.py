"""A second process that compiles units while the first goes on compiling their callers.

Why
---
numba compiles on one thread under one lock: a cold first run uses one core. A unit
(:mod:`flowfem.numba_units`) whose return type is declared needs nothing from its caller
but its argument types, and its caller needs nothing from it but that return type and, once
the caller runs, its address. So the unit can be compiled in another process, into numba's
disk cache, while this one compiles the rest; this process loads it from the cache when its
own compilation ends. On two cores the contact unit (about half of a cold tracker compile)
and the driver with its flow and steppers then compile side by side.

How
---
When a caller's typing reaches a unit with a declared return type that is neither compiled
here nor in the disk cache, :func:`submit` sends ``(module, name, argument types)`` to the
worker (one at a time: a unit asked for while one is on its way compiles here) and the
caller is typed with the declared return type. When the outermost compilation of this
process ends (numba's ``numba:compile`` event, before any compiled code can run), the worker's
answer is awaited and the unit loaded from the cache; its declared return type is checked.
If the worker failed, or left nothing in the cache, the unit compiles here: an offload can
cost time, never a result. The worker starts with this process's first compilation (its
imports, about a second, overlap it) and ends with this process.

Off with ``BACTOSIM_NUMBA_OFFLOAD=0`` (the worker itself runs so); a unit whose dispatcher
has no disk cache compiles here (nothing to hand over).
"""

from __future__ import annotations

import atexit
import os
import pickle
import subprocess
import sys

from numba.core import caching, event

ENV = "BACTOSIM_NUMBA_OFFLOAD"
_pending: dict[str, tuple] = {}  # symbol -> (unit, argument types) the worker compiles
_deferred: dict[str, tuple] = {}  # symbol -> (unit, argument types) compiled at the end here
_state = {"worker": None, "broken": False, "depth": 0, "finishing": False}


def enabled() -> bool:
    """True unless ``BACTOSIM_NUMBA_OFFLOAD=0``."""
    return os.environ.get(ENV, "1") != "0"


def pending(symbol: str) -> bool:
    """True while the worker compiles the unit behind ``symbol``, or while it waits to be
    compiled here at the end of the outermost compilation (a deferred unit)."""
    return symbol in _pending or symbol in _deferred


def defer(unit, argtypes) -> bool:
    """Compile ``unit`` for ``argtypes`` when the outermost compilation ends (True), if a
    compile is on its way in the worker or may be sent there; False: compile it now."""
    from .numba_units import _symbol

    if not enabled() or _state["finishing"] or _state["broken"]:
        return False
    _deferred[_symbol(unit, argtypes)] = (unit, argtypes)
    return True


def _in_cache(dispatcher, argtypes) -> bool:
    cache = getattr(dispatcher, "_cache", None)
    if not isinstance(cache, caching.Cache) or not cache._enabled:
        return True  # no disk cache: nothing to hand over, compile here
    try:
        key = cache._index_key(argtypes, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - unreadable index: compile here as numba would
        return True


class _Worker:
    """The second process: reads ``(module, name, argtypes)`` pickles on its stdin, compiles
    the unit into the disk cache and answers ``("ok", return type)`` or ``("error", text)``."""

    def __init__(self):
        env = dict(os.environ, **{ENV: "0"})
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from flowfem.numba_offload import serve; serve()"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
        )

    def send(self, msg) -> None:
        pickle.dump(msg, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
        self.proc.stdin.flush()

    def recv(self):
        return pickle.load(self.proc.stdout)

    def close(self) -> None:
        try:
            self.proc.stdin.close()
            self.proc.wait(timeout=10)
        except Exception:  # noqa: BLE001 - at exit: a worker that will not stop is killed
            self.proc.kill()


def _worker():
    if _state["worker"] is None and not _state["broken"]:
        try:
            _state["worker"] = _Worker()
            atexit.register(_state["worker"].close)
        except OSError:
            _state["broken"] = True
    return _state["worker"]


def shutdown() -> None:
    """End the worker now (it ends with this process otherwise); a later offload starts a
    new one."""
    w, _state["worker"] = _state["worker"], None
    if w is not None:
        atexit.unregister(w.close)
        w.close()


def submit(unit, dispatcher, argtypes) -> bool:
    """Send a cold compile of ``unit`` for ``argtypes`` to the worker (True also while it is
    there); False (compile here) when the unit declares no return type, offloading is off,
    the worker is busy with another unit or broken, the unit is in the disk cache, or its
    function says ``compile_here = True`` (a trivial one: the worker would cost more)."""
    from .numba_units import _symbol

    symbol = _symbol(unit, argtypes)
    if symbol in _pending:
        return True  # typed again while the worker compiles it
    if unit.returns is None or not enabled() or _state["finishing"] or _pending:
        return False
    if getattr(dispatcher.py_func, "compile_here", False) or _in_cache(dispatcher, argtypes):
        return False
    w = _worker()
    if w is None:
        return False
    try:
        w.send((unit.module, unit.name, argtypes))
    except (OSError, pickle.PicklingError):
        _state["broken"] = True
        return False
    _pending[symbol] = (unit, argtypes)
    return True


def finish() -> None:
    """Compile the deferred units, then await the worker's compiles and point their symbols
    at the units (loaded from the disk cache, or compiled here if the worker left nothing
    there)."""
    from .numba_units import point

    if _state["finishing"]:
        return
    _state["finishing"] = True
    try:
        while _deferred:  # compiled here while the worker may still be busy
            symbol, (unit, argtypes) = _deferred.popitem()
            point(symbol, unit.module, unit.name, argtypes)
        while _pending:
            symbol, (unit, argtypes) = next(iter(_pending.items()))
            try:
                _state["worker"].recv()  # ("ok", type) or ("error", text): loaded below
            except Exception:  # noqa: BLE001 - a dead worker: compile here from now on
                _state["broken"] = True
            del _pending[symbol]
            point(symbol, unit.module, unit.name, argtypes)
    finally:
        _state["finishing"] = False


class _Outermost(event.Listener):
    """Starts the worker with the first compilation; calls :func:`finish` when the
    outermost compilation ends."""

    def on_start(self, ev):
        _state["depth"] += 1
        if _state["depth"] == 1 and enabled():
            _worker()  # started with the first compile: its imports overlap this one

    def on_end(self, ev):
        _state["depth"] -= 1
        if _state["depth"] == 0 and (_pending or _deferred):
            finish()


event.register("numba:compile", _Outermost())


def serve() -> None:
    """The worker's loop (see :class:`_Worker`)."""
    from .numba_units import find

    inp = sys.stdin.buffer
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # what compiled code or numba prints goes to stderr, not the protocol
    while True:
        try:
            module, name, argtypes = pickle.load(inp)
        except EOFError:
            return
        try:
            cres = find(module, name).compile(argtypes)
            reply = ("ok", str(cres.signature.return_type))
        except Exception as e:  # noqa: BLE001 - reported; the caller compiles it itself
            reply = ("error", f"{type(e).__name__}: {e}")
        pickle.dump(reply, out)
        out.flush()
