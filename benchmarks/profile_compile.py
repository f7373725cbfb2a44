"""Where a cold start's compilation goes: numba's compile events of one first ``case.run()``.

Runs the small case of ``bench_cold_start.py`` once in this interpreter (point
``NUMBA_CACHE_DIR`` at an empty folder for a cold start) and prints every compiled function as
a tree (a callee is compiled while its caller is typed), with its own time ("self": typing,
lowering, and linking, optimising and generating the code of everything it calls that is not
inlined) and its time with its callees ("incl"). A function above ``--min`` s of "incl" is
shown. What the numbers taught the driver's layout is in ``tracker/driver.py``'s docstring.
Everything compiles in this process (``BACTOSIM_NUMBA_OFFLOAD=0`` unless set otherwise): a
unit compiled in :mod:`flowfem.numba_offload`'s worker would be missing from the tree.

    NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/profile_compile.py [--rows 4] [--min 0.5]
"""

from __future__ import annotations

import argparse
import os
import time

from numba.core import event


class _Tree(event.Listener):
    """Compile events as a tree of ``{"name", "t0", "incl", "child", "kids"}``."""

    def __init__(self):
        self.roots, self.stack = [], []

    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        node = {"name": f"{f.__module__}.{f.__qualname__}", "t0": time.perf_counter()}
        node.update(kids=[], child=0.0, incl=0.0)
        (self.stack[-1]["kids"] if self.stack else self.roots).append(node)
        self.stack.append(node)

    def on_end(self, ev):
        node = self.stack.pop()
        node["incl"] = time.perf_counter() - node["t0"]
        if self.stack:
            self.stack[-1]["child"] += node["incl"]


def _show(node, depth, least):
    if node["incl"] >= least:
        own = node["incl"] - node["child"]
        print(f"{'  ' * depth}{node['name']}: self {own:.2f} s, incl {node['incl']:.2f} s")
    for kid in node["kids"]:
        _show(kid, depth + 1, least)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=4, help="post rows of the case (default 4)")
    ap.add_argument("--min", type=float, default=0.5, help="least 'incl' time shown (s)")
    args = ap.parse_args(argv)
    os.environ.setdefault("BACTOSIM_NUMBA_OFFLOAD", "0")  # read when a compile starts
    from cases import load_case

    case = load_case("posts_circular", overrides={"layout": {"n_rows": args.rows}})
    case.field()
    tree = _Tree()
    event.register("numba:compile", tree)
    t = time.perf_counter()
    case.run()
    first = time.perf_counter() - t
    event.unregister("numba:compile", tree)
    own = sum(n["incl"] for n in tree.roots)
    print(f"first case.run(): {first:.1f} s, of which {own:.1f} s in numba's compile events")
    for root in tree.roots:
        _show(root, 0, args.min)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
