r"""Fixed-step explicit Runge-Kutta integration on plain tuples of floats.

Classical fourth-order Runge-Kutta for :math:`\dot x = f(t, x, \ldots)` over a
step split into ``n`` equal sub-steps :math:`\delta = h/n`:

.. math::

    k_1 = f(x),\ k_2 = f(x + \tfrac{\delta}{2}k_1),\ k_3 = f(x + \tfrac{\delta}{2}k_2),\
    k_4 = f(x + \delta k_3),\quad x \leftarrow x + \tfrac{\delta}{6}(k_1 + 2k_2 + 2k_3 + k_4)

The models here are autonomous over one communication step (inputs held), so the
time argument is passed as 0. Plain tuples keep the per-step cost low: numpy on
three- or four-element vectors is slower than Python floats.

A communication step :math:`h` is split into :math:`n = \max(1, \lceil h/h_{max} - 10^{-9}\rceil)`
sub-steps of at most ``max_step`` :math:`h_{max}` (:func:`substeps`), and :math:`n` is bounded by
:data:`MAX_SUBSTEPS`: a step that would need more is refused (``ValueError``) rather than run
for minutes.
"""
from __future__ import annotations

import math

__all__ = ["MAX_SUBSTEPS", "rk4_advance", "rk4_timed", "substeps"]

#: Most RK4 sub-steps of one communication step: the whole 10 s scenario in one step at the
#: default max_step of 1e-4 s; the C models keep the same bound.
MAX_SUBSTEPS = 100_000


def substeps(step: float, max_step: float) -> int:
    """Number of RK4 sub-steps of at most ``max_step`` for a communication step ``step``.

    Raises
    ------
    ValueError
        If the step needs more than :data:`MAX_SUBSTEPS` sub-steps, with the step, ``max_step``
        and the longest step allowed.
    """
    ratio = step / max_step - 1e-9
    if not ratio <= MAX_SUBSTEPS:
        raise ValueError(f"communication step size = {step!r} is invalid with max_step = {max_step!r}: allowed "
                         f"range <= {MAX_SUBSTEPS} * max_step = {MAX_SUBSTEPS * max_step!r} s "
                         f"(at most {MAX_SUBSTEPS} RK4 sub-steps per step)")
    return max(1, math.ceil(ratio))


def rk4_advance(rhs, state: tuple, step: float, n: int, args: tuple) -> tuple:
    """Advance ``state`` by ``step`` with ``n`` RK4 sub-steps of ``rhs(t, state, *args)``."""
    size = len(state)
    if size == 3:
        return _rk4_3(rhs, state, step, n, args)
    if size == 4:
        return _rk4_4(rhs, state, step, n, args)
    return _rk4_any(rhs, state, step, n, args)


def _rk4_any(rhs, state, step, n, args):
    delta = step / n
    half = 0.5 * delta
    sixth = delta / 6.0
    x = state
    for _ in range(n):
        k1 = rhs(0.0, x, *args)
        k2 = rhs(0.0, tuple(xi + half * ki for xi, ki in zip(x, k1)), *args)
        k3 = rhs(0.0, tuple(xi + half * ki for xi, ki in zip(x, k2)), *args)
        k4 = rhs(0.0, tuple(xi + delta * ki for xi, ki in zip(x, k3)), *args)
        x = tuple(xi + sixth * (a + 2.0 * b + 2.0 * c + d)
                  for xi, a, b, c, d in zip(x, k1, k2, k3, k4))
    return x


# Unrolled for the three- and four-state models: the hot path of every doStep.
def _rk4_3(rhs, state, step, n, args):
    delta = step / n
    half = 0.5 * delta
    sixth = delta / 6.0
    x0, x1, x2 = state
    for _ in range(n):
        a0, a1, a2 = rhs(0.0, (x0, x1, x2), *args)
        b0, b1, b2 = rhs(0.0, (x0 + half * a0, x1 + half * a1, x2 + half * a2), *args)
        c0, c1, c2 = rhs(0.0, (x0 + half * b0, x1 + half * b1, x2 + half * b2), *args)
        d0, d1, d2 = rhs(0.0, (x0 + delta * c0, x1 + delta * c1, x2 + delta * c2), *args)
        x0 += sixth * (a0 + 2.0 * (b0 + c0) + d0)
        x1 += sixth * (a1 + 2.0 * (b1 + c1) + d1)
        x2 += sixth * (a2 + 2.0 * (b2 + c2) + d2)
    return (x0, x1, x2)


def _rk4_4(rhs, state, step, n, args):
    delta = step / n
    half = 0.5 * delta
    sixth = delta / 6.0
    x0, x1, x2, x3 = state
    for _ in range(n):
        a0, a1, a2, a3 = rhs(0.0, (x0, x1, x2, x3), *args)
        b0, b1, b2, b3 = rhs(0.0, (x0 + half * a0, x1 + half * a1, x2 + half * a2, x3 + half * a3), *args)
        c0, c1, c2, c3 = rhs(0.0, (x0 + half * b0, x1 + half * b1, x2 + half * b2, x3 + half * b3), *args)
        d0, d1, d2, d3 = rhs(0.0, (x0 + delta * c0, x1 + delta * c1, x2 + delta * c2, x3 + delta * c3), *args)
        x0 += sixth * (a0 + 2.0 * (b0 + c0) + d0)
        x1 += sixth * (a1 + 2.0 * (b1 + c1) + d1)
        x2 += sixth * (a2 + 2.0 * (b2 + c2) + d2)
        x3 += sixth * (a3 + 2.0 * (b3 + c3) + d3)
    return (x0, x1, x2, x3)


def rk4_timed(rhs, state, step: float, n: int, args) -> tuple:
    """RK4 as :func:`rk4_advance`, passing the time within the step (``j*delta`` ...) to ``rhs``."""
    delta = step / n
    half = 0.5 * delta
    sixth = delta / 6.0
    x = tuple(state)
    for j in range(n):
        t = j * delta
        middle = t + half
        k1 = rhs(t, x, *args)
        k2 = rhs(middle, tuple(xi + half * ki for xi, ki in zip(x, k1)), *args)
        k3 = rhs(middle, tuple(xi + half * ki for xi, ki in zip(x, k2)), *args)
        k4 = rhs(t + delta, tuple(xi + delta * ki for xi, ki in zip(x, k3)), *args)
        x = tuple(xi + sixth * (a + 2.0 * (b + c) + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4))
    return x
