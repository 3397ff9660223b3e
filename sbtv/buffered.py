"""CasADi Functions evaluated in place on numpy arrays (bottom layer: the SQP, the KKT
verification and the model's numeric read-back share it)."""

from __future__ import annotations

import threading
import weakref
from collections.abc import Callable

import casadi as ca
import numpy as np

_THREAD = threading.local()
"""``_THREAD.table``: this thread's Buffered evaluations, per owner (weakly) and name."""


def in_place(owner: object, name: str, build: Callable[[], ca.Function]) -> Buffered:
    """This thread's :class:`Buffered` of the Function ``build()`` makes, built once per
    ``owner`` (held weakly: the entry goes with it), ``name`` and thread. Buffers are not
    shareable between threads, which overwrite each other's inputs."""
    table = _THREAD.__dict__.setdefault("table", weakref.WeakKeyDictionary())
    per_owner = table.setdefault(owner, {})
    if name not in per_owner:
        per_owner[name] = Buffered(build())
    return per_owner[name]


def densified(fn: ca.Function) -> ca.Function:
    """``fn`` with every output dense (what :class:`Buffered` needs), the same numbers."""
    ins = [ca.SX.sym(f"in{k}", fn.size1_in(k), fn.size2_in(k)) for k in range(fn.n_in())]
    return ca.Function(f"{fn.name()}_dense", ins, [ca.densify(o) for o in fn.call(ins)])


class Buffered:
    """A CasADi Function evaluated in place on preallocated numpy arrays
    (``Function.buffer``), which avoids the plain call's conversion of every output to a
    DM and then to numpy (most of an evaluation's time: docs/solver-tuning.md). Outputs
    must be dense; each call returns copies, so results may be kept."""

    def __init__(self, fn: ca.Function) -> None:
        self.ins = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.outs = [np.zeros((fn.size1_out(i), fn.size2_out(i)), order="F")
                     for i in range(fn.n_out())]
        for i in range(fn.n_out()):
            if fn.nnz_out(i) != fn.numel_out(i):
                raise ValueError(f"output {i} of {fn.name()} is not dense")
        self.buf, self.trigger = fn.buffer()
        # CasADi's stubs declare a size argument that the binding refuses (it takes the
        # size from the memoryview), hence the ignores
        for i, a in enumerate(self.ins):
            self.buf.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        for i, o in enumerate(self.outs):
            self.buf.set_res(i, memoryview(o.reshape(-1, order="F")))  # type: ignore[call-arg, arg-type]

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for a, v in zip(self.ins, args, strict=True):
            a[:] = v
        self.trigger()
        return [o.copy() for o in self.outs]
