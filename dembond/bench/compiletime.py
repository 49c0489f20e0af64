"""Compile time per kernel family, from numba's compile events.

numba announces each compilation ("numba:compile" start and end). Nested compilations (a kernel
compiling the kernels it calls) are charged to the innermost one only, so the families' times add
up to the process's whole compile time. A family is the kernel module (kernels/bonds.py: "bonds");
numba's own helpers compiled on the way (sorting, array functions) count as "numba".
"""

from __future__ import annotations

import time
from collections import defaultdict

from numba.core import event


def family_of(dispatcher) -> str:
    module = getattr(dispatcher.py_func, "__module__", "") or ""
    return module.rsplit(".", 1)[-1] if module.startswith("dembond.kernels") else "numba"


class CompileTimes(event.Listener):
    """Install with `with CompileTimes() as times:`; `times.by_family` maps family -> seconds."""

    def __init__(self):
        self.by_family = defaultdict(float)
        self._stack = []  # [family, start, seconds spent in nested compilations]

    def on_start(self, ev):
        self._stack.append([family_of(ev.data["dispatcher"]), time.perf_counter(), 0.0])

    def on_end(self, ev):
        family, start, nested = self._stack.pop()
        spent = time.perf_counter() - start
        self.by_family[family] += spent - nested
        if self._stack:
            self._stack[-1][2] += spent

    def __enter__(self):
        event.register("numba:compile", self)
        return self

    def __exit__(self, *exc):
        event.unregister("numba:compile", self)
        return False

    def as_dict(self) -> dict:
        return {name: round(seconds, 3) for name, seconds in sorted(self.by_family.items(), key=lambda kv: -kv[1])}
