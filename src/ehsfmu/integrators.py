r"""Fixed-step explicit Runge-Kutta integration on plain tuples of floats.

Classical fourth-order Runge-Kutta for :math:`\dot x = f(t, x, \ldots)` over a
step split into ``n`` equal sub-steps :math:`\delta = h/n`:

.. math::

    k_1 = f(x),\ k_2 = f(x + \tfrac{\delta}{2}k_1),\ k_3 = f(x + \tfrac{\delta}{2}k_2),\
    k_4 = f(x + \delta k_3),\quad x \leftarrow x + \tfrac{\delta}{6}(k_1 + 2k_2 + 2k_3 + k_4)

The models here are autonomous over one communication step (inputs held), so the
time argument is passed as 0. Plain tuples keep the per-step cost low: numpy on
three- or four-element vectors is slower than Python floats.
"""
from __future__ import annotations

__all__ = ["rk4_advance"]


def rk4_advance(rhs, state: tuple, step: float, n: int, args: tuple) -> tuple:
    """Advance ``state`` by ``step`` with ``n`` RK4 sub-steps of ``rhs(t, state, *args)``."""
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
