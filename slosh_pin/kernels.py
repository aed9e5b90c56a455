"""The optional C kernels of the hot path (``slosh_pin/_kernels.c``, built by setup.py when the machine
has a C compiler).

Two of them compute exactly what the plain-float Python functions compute, with the same operations
in the same order (no fused multiply-add), so results are bit-for-bit the same with or without them
(tests/test_kernels.py): :func:`slosh_pin.pivot.joint_torque3` for every joint
(``pivot_torque(q, v, table, out)``) and :func:`slosh_pin.so3.jr_inv_apply3` for every joint's Lie
chart (``jr_inv_rows(u, v, out)``), at any joint count (from VECTORISE_FROM joints on, the Python
path they replace is numpy's vectorised form, equal to them to rounding). What they save is Python's
per-float or per-call overhead: on a two-joint stack Dynamics.acceleration costs about 4.2x a bare
``pin.aba`` call in Python and 1.4-1.7x with them (benchmarks/bench_stacks.py reports both); at six
joints numpy's form took 30 us against 2 us. The third, ``Remainder``, is etd4's whole stage
(:meth:`slosh_pin.expint.ETD4.remainder`) in one call: it still calls Pinocchio (``pin.integrate``,
``pin.aba``, ``pin.exp6``, ``SE3.actInv``, ``pin.Jlog6``) for all of Pinocchio's work, and does the
vector glue between those calls in C; its sums run in another order than BLAS's, so it agrees with
the Python path to rounding rather than bit for bit (tested).

``COMPILED`` is True when the extension loaded; ``SLOSH_PIN_PURE_PYTHON=1`` in the environment turns
it off (the tests compare both paths).
"""
from __future__ import annotations

import os
from types import SimpleNamespace

try:
    if os.environ.get("SLOSH_PIN_PURE_PYTHON", "") not in ("", "0"):
        raise ImportError("SLOSH_PIN_PURE_PYTHON is set")
    from ._kernels import Remainder, jr_inv_rows, pivot_torque
    native = SimpleNamespace(pivot_torque=pivot_torque, jr_inv_rows=jr_inv_rows, Remainder=Remainder)
except ImportError:  # no compiler at install time, or turned off: the Python path
    native = None

COMPILED = native is not None

__all__ = ["COMPILED", "native"]
