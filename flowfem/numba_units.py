"""Compiled units: numba functions that callers call through a pointer instead of linking.

Why
---
numba links every compiled callee into its caller: the callee's LLVM module is copied into
the caller's, and the caller's whole module (its own code and every callee's, down the call
tree) is optimised at -O3 and turned into machine code again. A program of a few large
pieces called from one driver (the tracker: a trial step, a right-hand side, a contact rule)
is thus optimised once per piece and once more inside the driver, and the driver's module is
the largest of all. A cold first ``case.run()`` spent about a quarter of its compilation in
LLVM, most of it on code that had already been optimised (``benchmarks/profile_compile.py``).

What a unit is
--------------
A :class:`Unit` is called from compiled code like a function. Its ``resolve`` function gets
the call's argument types and returns the Python function to compile for them (the same
function for the same types); the unit compiles it once per argument types, as a dispatcher
of its own (cached on disk, with no CPython or C wrapper: a unit is called from compiled
code only), and the caller calls its machine code through a pointer held in a global
variable named after the unit and the argument types. The caller's module holds a declaration
of that variable, not the callee's code: each unit is optimised and generated once. The
price is an indirect call that LLVM cannot inline: a unit is for a piece that does much work
per call (a step, a contact resolution), not for a leaf function called in a loop.

Cache loads: a caller loaded from numba's disk cache was never typed in this process, so
nothing compiled its units. Each call site registers, in the caller's ``reload_init`` (numba
runs these before it loads a cached library), a loader that compiles the unit for the same
types (from the cache, in turn) and points the global at it, so the cached caller finds its
callees as a freshly compiled one does.

Declared return types: a unit that declares its return type (``returns``) lets its caller be
typed without it. A cold compile of such a unit may then run in a second process
(:mod:`flowfem.numba_offload`); a *lazy* one is not compiled with its caller at all, only
when :meth:`Unit.prepare` is called before a run that can reach it (the tracker's Brownian
kick, deposition and near-wall factors, each behind an option that is off in most runs).

Calls compute the same as a linked call: the callee's machine code is its own, optimised
alone, and the arguments and return value pass by numba's calling convention (``tests/
test_numba_units.py``; the tracker's regression set compares trajectories bit for bit).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib
from types import FunctionType, MethodType

from llvmlite import binding as ll
from llvmlite import ir as llvmir
from numba import njit, types
from numba.core import caching, cgutils, imputils, serialize
from numba.core.dispatcher import Dispatcher
from numba.core.runtime import rtsys
from numba.core.typing import signature
from numba.extending import lower_builtin, models, register_model, typeof_impl

from . import numba_offload

# the options of a unit's dispatcher: cached, and called from compiled code only
JIT_OPTIONS = {"cache": True, "no_cpython_wrapper": True, "no_cfunc_wrapper": True}
_PREFIX = "bactosim.unit$"
_CELLS: dict[str, ctypes.c_void_p] = {}  # symbol -> the pointer cell its callers read
_UNITS: dict[tuple[str, str], Unit] = {}  # (module, name) -> the unit, made at its import
_LOADERS: dict[str, functools.partial] = {}  # symbol -> the loader its callers reload with


class Unit:
    """A compiled function its callers call through a pointer (see the module docstring).

    Parameters
    ----------
    name : str
        The unit's name, unique in ``module`` (a cached caller finds it by this).
    module : str
        The module that makes the unit at import (``__name__`` of the defining module).
    resolve : callable
        ``resolve(*argument_types) -> function``: the Python function to compile for these
        numba argument types (unliteral), the same object for the same types; ``None`` if
        the unit takes no such arguments (a typing error names the unit).
    returns : numba type, optional
        The unit's return type, for every argument types: given, a caller can be typed
        before the unit is compiled, and a cold compile of the unit may run in a second
        process while the caller's compilation goes on (:mod:`flowfem.numba_offload`; the
        compiled unit's return type is checked against it).
    lazy : bool
        With ``returns``: compiling a caller does not compile the unit; :meth:`prepare`
        does, before a run that can call it (a unit behind an option that is off is never
        compiled). A call that was not prepared raises numba's ``RuntimeError`` for an
        unresolved symbol: an error, never a wrong result.
    defer : bool
        With ``returns``, and the second process on: the unit is compiled when this
        process's outermost compilation ends, not while its caller is typed (a piece the
        caller meets before the unit it offloads: the offload starts sooner, and the
        deferred piece compiles while this process would wait for the worker).
    """

    def __init__(self, name: str, module: str, resolve, returns=None, lazy=False, defer=False):
        if (module, name) in _UNITS:
            raise ValueError(f"a unit {module}.{name} exists")
        if (lazy or defer) and returns is None:
            raise ValueError(f"a lazy or deferred unit ({module}.{name}) declares its type")
        self.name, self.module, self._resolve, self.returns = name, module, resolve, returns
        self.lazy, self.defer = lazy, defer
        self._wanted: dict[str, tuple] = {}  # symbol -> argument types a caller holds
        _UNITS[(module, name)] = self
        self._dispatchers: dict[int, object] = {}  # id(function) -> its dispatcher

        def lower(context, builder, sig, args):
            return _lower_call(context, builder, sig, args, self)

        lower_builtin(self, types.VarArg(types.Any))(lower)

    def dispatcher(self, argtypes):
        """The dispatcher that compiles the unit for ``argtypes`` (None if none resolves)."""
        fn = self._resolve(*argtypes)
        if fn is None:
            return None
        d = self._dispatchers.get(id(fn))
        if d is None:
            d = self._dispatchers[id(fn)] = njit(**JIT_OPTIONS)(fn)
            if isinstance(getattr(d, "_cache", None), caching.FunctionCache):
                d._cache._index_key = MethodType(_stable_index_key, d._cache)
        return d

    def compile(self, argtypes):
        """The compile result of the unit for ``argtypes`` (compiled or loaded from cache)."""
        d = self.dispatcher(argtypes)
        if d is None:
            raise TypeError(f"unit {self.module}.{self.name} takes no arguments {argtypes}")
        d.compile(argtypes)
        return d.overloads[argtypes]

    def compiled(self, argtypes) -> bool:
        """True if the unit is compiled (or loaded) for ``argtypes`` in this process."""
        d = self.dispatcher(argtypes)
        return d is not None and argtypes in d.overloads

    def prepare(self) -> None:
        """Compile (or load) a lazy unit for every argument types its compiled callers call
        it with, and point them at it."""
        while self._wanted:
            symbol, argtypes = self._wanted.popitem()
            _point_at(_cell(symbol), self, argtypes)

    def __call__(self, *args):
        raise TypeError(f"unit {self.name} is called from compiled code only")

    def __repr__(self):
        return f"Unit({self.module}.{self.name}, {len(self._dispatchers)} functions)"


def renamed(f, name: str):
    """A copy of the Python function of the compiled ``f`` under another name, for a unit of
    it: numba caches it in a file of its own (one name, one file; the Python-callable ``f``
    keeps its file, and its wrappers)."""
    py = f.py_func
    g = FunctionType(py.__code__, py.__globals__, name, py.__defaults__, py.__closure__)
    g.__qualname__, g.__module__, g.__doc__ = name, py.__module__, py.__doc__
    return g


def _stable(x):
    """A closure variable as its cache key hashes it: a compiled function by its module and
    name (numba pickles a dispatcher with a random id, different in every process)."""
    if isinstance(x, Dispatcher):
        return ("dispatcher", x.py_func.__module__, x.py_func.__qualname__)
    return x


def _stable_index_key(cache, sig, codegen):
    """numba's cache key of a function (signature, machine, bytecode and closure hashes),
    with the closure's compiled functions hashed by name: a unit that closes over them is
    found in the cache by a later process, which numba's own key never matches."""
    py = cache._py_func
    cells = tuple(_stable(c.cell_contents) for c in (py.__closure__ or ()))
    code = hashlib.sha256(py.__code__.co_code).hexdigest()
    closure = hashlib.sha256(serialize.dumps(cells) if cells else b"").hexdigest()
    return (sig, codegen.magic_tuple(), (code, closure))


def unit(fn=None, *, returns=None, lazy=False):
    """Decorator: ``fn`` as a :class:`Unit` that compiles ``fn`` itself for any argument
    types (a function called from compiled code only, where ``@njit(cache=True)`` would
    stand); ``@unit(returns=..., lazy=...)`` as in :class:`Unit`."""
    if fn is None:
        return lambda f: unit(f, returns=returns, lazy=lazy)
    u = Unit(fn.__qualname__, fn.__module__, lambda *argtypes: fn, returns=returns, lazy=lazy)
    u.__doc__, u.__wrapped__ = fn.__doc__, fn
    return u


class UnitType(types.Callable):
    """The numba type of one :class:`Unit`: a call resolves and compiles the unit."""

    def __init__(self, unit: Unit):
        self.unit = unit
        self._sigs: dict = {}
        super().__init__(name=f"Unit({unit.module}.{unit.name})")

    @property
    def key(self):
        return (self.unit.module, self.unit.name)

    def get_call_type(self, context, args, kws):
        if kws:
            return None
        argtypes = tuple(types.unliteral(a) for a in args)
        d = self.unit.dispatcher(argtypes)
        if d is None:
            return None
        if argtypes in d.overloads:
            restype = d.overloads[argtypes].signature.return_type
        elif (
            self.unit.lazy
            or (self.unit.defer and numba_offload.defer(self.unit, argtypes))
            or numba_offload.submit(self.unit, d, argtypes)
        ):
            restype = self.unit.returns  # compiled later, or elsewhere: the type is enough
        else:
            restype = self.unit.compile(argtypes).signature.return_type
        sig = signature(restype, *argtypes)
        self._sigs[argtypes] = sig
        return sig

    def get_call_signatures(self):
        return list(self._sigs.values()), True

    def get_impl_key(self, sig):
        return self.unit  # each unit registers its own lowering


@typeof_impl.register(Unit)
def _typeof_unit(val, c):
    return UnitType(val)


register_model(UnitType)(models.OpaqueModel)


@imputils.lower_constant(UnitType)
def _unit_constant(context, builder, ty, pyval):
    return context.get_dummy_value()


def _symbol(unit: Unit, argtypes) -> str:
    """The global holding the unit's address for ``argtypes``: the same in every process
    (numba types are named by their value)."""
    digest = hashlib.sha256(repr(argtypes).encode()).hexdigest()[:20]
    return f"{_PREFIX}{unit.module}.{unit.name}${digest}"


def find(module: str, name: str) -> Unit:
    """The unit ``module.name`` (importing its module)."""
    importlib.import_module(module)
    return _UNITS[(module, name)]


def point(symbol: str, module: str, name: str, argtypes) -> None:
    """Compile (or load) unit ``module.name`` for ``argtypes`` and point ``symbol`` at its
    machine code: the loader a cached caller runs before numba loads it. A unit compiled in
    the second process is pointed at once that compile ends (before the caller can run)."""
    cell = _cell(symbol)
    if numba_offload.pending(symbol):
        return
    u = find(module, name)
    if u.lazy and not u.compiled(argtypes):
        u._wanted[symbol] = argtypes  # until prepare()
        return
    _point_at(cell, u, argtypes)


def _point_at(cell, u: Unit, argtypes) -> None:
    module, name = u.module, u.name
    cres = u.compile(argtypes)
    # a constant's literal type has the declared type's layout: Literal[int](0) is an int64
    if u.returns is not None and types.unliteral(cres.signature.return_type) != u.returns:
        raise TypeError(
            f"unit {module}.{name} returns {cres.signature.return_type}, declared {u.returns}"
        )
    address = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    if not address:
        raise RuntimeError(f"unit {module}.{name}{argtypes}: no machine code")
    cell.value = address


def _cell(symbol: str) -> ctypes.c_void_p:
    """The pointer cell behind ``symbol``, registered with LLVM on first use; until a unit is
    pointed at, it holds numba's abort for unresolved symbols (an error, not a crash)."""
    cell = _CELLS.get(symbol)
    if cell is None:
        abort = rtsys.library.get_pointer_to_function("nrt_unresolved_abort")
        cell = _CELLS[symbol] = ctypes.c_void_p(abort)
        ll.add_symbol(symbol, ctypes.addressof(cell))
    return cell


def _lower_call(context, builder, sig, args, unit: Unit):
    argtypes = tuple(sig.args)
    symbol = _symbol(unit, argtypes)
    point(symbol, unit.module, unit.name, argtypes)
    loader = _LOADERS.get(symbol)
    if loader is None:
        loader = _LOADERS[symbol] = functools.partial(
            point, symbol, unit.module, unit.name, argtypes
        )
    context.active_code_library._reload_init.add(loader)
    fnty = context.call_conv.get_function_type(sig.return_type, argtypes)
    module = builder.module
    try:
        gv = module.get_global(symbol)
    except KeyError:
        gv = llvmir.GlobalVariable(module, llvmir.IntType(8).as_pointer(), name=symbol)
        gv.linkage = "external"
    fn = builder.bitcast(builder.load(gv), fnty.as_pointer())
    status, res = context.call_conv.call_function(builder, fn, sig.return_type, argtypes, args)
    with cgutils.if_unlikely(builder, status.is_error):
        context.call_conv.return_status_propagate(builder, status)
    return imputils.fix_returning_optional(context, builder, sig, status, res)
