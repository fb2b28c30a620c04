r"""Sliding-mode force law on the high-gain observer's estimate, eq. (10)-(22).

With the estimate :math:`\hat x` of the observer (8), the coordinates (10) are
:math:`\hat z_1 = \hat x_1`, :math:`\hat z_2 = \hat x_2`,
:math:`\hat z_3 = -\frac{k_s}{m}\hat x_1 - \frac{c}{m}\hat x_2 + \frac{k_s}{m}\hat x_3`,
the tracking errors :math:`\hat e_1 = y_d - \hat z_1`, :math:`\hat e_2 = \dot y_d - \hat z_2`,
:math:`\hat e_3 = \ddot y_d - \hat z_3`, and the sliding surface (13)
:math:`\hat s = a^2\hat e_1 + 2a\hat e_2 + \hat e_3`. The law (22) is

.. math::

    u = \frac{m}{k_s g_2(\hat z_1)}\Big[a^2\hat e_2 + 2a\hat e_3 + y_d^{(3)}
        + \frac{k_s}{m}\big(1 + g_1(\hat z_1)\big)\hat z_2 + \frac{c}{m}\hat z_3 + w(\hat s)\Big]

so that :math:`\dot s = -w(s)` on the true state. **Erratum:** the paper prints
:math:`\ddot y_d` where the derivation (14) needs :math:`y_d^{(3)}`, the derivative of
:math:`e_3 = \ddot y_d - z_3`; this module implements the derivation. The switching term
:math:`w` is selectable:

- ``linear`` (default), eq. (16): :math:`w = \Gamma\hat s`, chattering-free;
- ``sign``, eq. (15): :math:`w = \Gamma_{sw}\,\mathrm{sign}(\hat s)`, with its own gain
  :math:`\Gamma_{sw}` [N/s³] since :math:`\hat s` is not small in magnitude;
- ``saturation``: :math:`w = \Gamma_{sw}\,\mathrm{sat}(\hat s/\phi)`, a boundary layer of width :math:`\phi`.

The valve voltage follows from eq. (4): :math:`V_{in} = u/\gamma` when the estimated
force rate :math:`\hat x_2 < 0`, :math:`V_{in} = u` otherwise, optionally clipped to
:math:`\pm V_{max}`.

:class:`HOSMC` combines observer and law as a sampled-data controller: at each
sampling instant it evaluates the law on the current estimate and the reference,
holds the voltage over the step, and integrates the observer over the step with the
held input and the held measurement.
"""
from __future__ import annotations

import math

from .integrators import rk4_advance
from .observers import high_gain_observer_gains, high_gain_observer_rhs
from .parameters import ControllerParameters
from .plant import coupling_gains

__all__ = ["switching_term", "sliding_mode_control", "valve_voltage", "HOSMC"]


def switching_term(s: float, p: ControllerParameters) -> float:
    """The switching term :math:`w(s)` for the law chosen in ``p.switching``."""
    if p.switching == 0:
        return p.Gamma * s
    if p.switching == 1:
        return p.switching_gain * (1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0))
    ratio = s / p.boundary_layer
    return p.switching_gain * (1.0 if ratio > 1.0 else (-1.0 if ratio < -1.0 else ratio))


def sliding_mode_control(xhat, reference, p: ControllerParameters) -> tuple[float, float]:
    """System input :math:`u` of law (22) and the surface :math:`\\hat s`.

    Parameters
    ----------
    xhat : sequence of 3 float
        Estimate :math:`(\\hat F, \\hat{\\dot F}, \\hat F_h)` [N, N/s, N].
    reference : sequence of 4 float
        :math:`(y_d, \\dot y_d, \\ddot y_d, y_d^{(3)})` [N, N/s, N/s², N/s³].
    """
    nominal = p.nominal
    x1, x2, x3 = xhat
    r, dr, d2r, d3r = reference
    a = p.a
    ks_m = nominal.ks / nominal.m
    c_m = nominal.c / nominal.m
    z3 = -ks_m * x1 - c_m * x2 + ks_m * x3
    e2 = dr - x2
    e3 = d2r - z3
    s = a * a * (r - x1) + 2.0 * a * e2 + e3
    g1_, g2_ = coupling_gains(x1, nominal)
    bracket = (a * a * e2 + 2.0 * a * e3 + d3r + ks_m * (1.0 + g1_) * x2 + c_m * z3
               + switching_term(s, p))
    return bracket / (ks_m * g2_), s


def valve_voltage(u: float, rate_estimate: float, p: ControllerParameters) -> float:
    """Valve voltage for system input ``u``, by the sign of the estimated force rate."""
    v_in = u / p.nominal.gamma if rate_estimate < 0.0 else u
    if p.saturate_output:
        limit = p.Vmax
        return limit if v_in > limit else (-limit if v_in < -limit else v_in)
    return v_in


class HOSMC:
    """High-gain observer and sliding-mode law as a sampled-data controller.

    Call :meth:`update_output` at a sampling instant (it sets :attr:`v_in` and
    :attr:`s`), then :meth:`advance` over the following step.
    """

    def __init__(self, params: ControllerParameters):
        self.params = params
        self.gains = high_gain_observer_gains(params.eps, params.nominal)
        self.reset()

    def reset(self) -> None:
        p = self.params
        self.xhat = (p.xhat1_0, p.xhat2_0, p.xhat3_0)
        self.v_in = 0.0
        self.s = 0.0
        self.u_applied = 0.0

    def update_output(self, reference) -> float:
        """Evaluate the law on the current estimate; returns and holds the valve voltage."""
        u, self.s = sliding_mode_control(self.xhat, reference, self.params)
        self.v_in = valve_voltage(u, self.xhat[1], self.params)
        # The observer must see the input the plant gets, after the limit.
        self.u_applied = self.v_in * self.params.nominal.gamma if self.xhat[1] < 0.0 else self.v_in
        return self.v_in

    def advance(self, step: float, measured_force: float) -> None:
        """Integrate the observer over ``step`` with input and measurement held."""
        n = max(1, math.ceil(step / self.params.max_step - 1e-9))
        self.xhat = rk4_advance(high_gain_observer_rhs, self.xhat, step, n,
                                (measured_force, self.u_applied, self.params.nominal, self.gains))
