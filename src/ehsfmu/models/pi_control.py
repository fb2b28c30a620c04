r"""Industrial PI force loop on the measured force, with output limit, anti-windup and an optional low-pass.

With the force error :math:`e = y_d - y_f` sampled at :math:`t_k` and held over the step h:

.. math::

    V_{in,k} = \mathrm{sat}_{V_{max}}\big(K_pe_k + I_k\big),\qquad
    I_{k+1} = I_k + K_i\,e_k\,h \quad\text{unless the output is limited and } e_k
    \text{ pushes further into the limit}

(conditional integration: the integrator freezes while it would wind up).

**Low-pass on the measured force** (``filter_cutoff`` :math:`f_c` [Hz]; 0: none, :math:`y_f = y`).
The first-order filter :math:`\dot y_f = 2\pi f_c\,(y - y_f)`, discretised exactly over the step
:math:`h_k` that precedes the sample :math:`y_k`, with the reading over that step taken as the new
sample (so that :math:`y_k` acts at :math:`t_k`, with no extra step of delay):

.. math::

    y_{f,0} = y_0,\qquad y_{f,k} = a_k\,y_{f,k-1} + (1 - a_k)\,y_k,\qquad a_k = e^{-2\pi f_c h_k}.

It starts at the first reading (no transient from zero), has unit gain at rest, and its phase lag
at the frequency :math:`\omega` is :math:`\arctan(\omega/(2\pi f_c))` to first order in h. A sample
may be taken again before the next step (an importer setting the inputs twice): the filter's state
:math:`y_{f,k-1}` advances only with the step (:meth:`PIForceController.advance`).

**Tuning rule** (:func:`pi_tuning`). From eq. (11), the valve voltage drives the force through

.. math::

    \frac{F(s)}{u(s)} = \frac{(k_s/m)\,g_2}{s\,\big(s^2 + (c/m)s + \omega_h^2\big)},\qquad
    \omega_h^2 = \frac{k_s}{m}\big(1 + g_1\big),

an integrator with the lightly damped oil-column resonance :math:`\omega_h` (2780 rad/s,
damping 0.015 at F = 1200 N). With a proportional gain the loop's phase crosses −180° at
:math:`\omega_h`, where :math:`|L| = K_p\kappa\,(k_s/m)g_2/((c/m)\,\omega_h^2)`;
:math:`\kappa = \gamma` when retracting (the larger valve gain) and 1 otherwise. :math:`K_p`
gives a gain margin :math:`G_m` (default 2, i.e. 6 dB) in the retracting direction; the
integral corner :math:`K_i/K_p` sits a factor ``corner_ratio`` (default 5) below the
extending crossover :math:`\omega_c = K_p(k_s/m)g_2/\omega_h^2`, so it costs little phase.
For the paper's actuator at 1200 N: :math:`K_p = 0.136` V/N, :math:`\omega_c = 24.6` rad/s,
:math:`K_i = 0.671` V/(N·s) (the defaults of :class:`ehsfmu.models.parameters.PIParameters`).
"""
from __future__ import annotations

import math

from .parameters import ActuatorParameters, PIParameters
from .plant import coupling_gains

__all__ = ["pi_tuning", "PIForceController"]


def pi_tuning(actuator: ActuatorParameters, operating_force: float = 1200.0, gain_margin: float = 2.0,
              corner_ratio: float = 5.0) -> tuple[float, float]:
    """:math:`(K_p, K_i)` [V/N, V/(N·s)] by the rule of the module docstring."""
    g1_, g2_ = coupling_gains(operating_force, actuator)
    ks_m, c_m = actuator.ks / actuator.m, actuator.c / actuator.m
    resonance_sq = ks_m * (1.0 + g1_)
    plant_at_resonance = ks_m * g2_ / (c_m * resonance_sq)
    kp = 1.0 / (gain_margin * actuator.gamma * plant_at_resonance)
    crossover = kp * ks_m * g2_ / resonance_sq
    return kp, kp * crossover / corner_ratio


class PIForceController:
    """The PI loop as a sampled-data controller (same protocol as :class:`ehsfmu.models.control.HOSMC`)."""

    def __init__(self, params: PIParameters):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.error = 0.0
        self.v_in = 0.0
        self.limited = 0
        self.filtered = 0.0           # y_f,k: the filtered reading of the last sample [N]
        self.filtered_before = 0.0    # y_f,k-1: the filtered reading the next sample starts from [N]
        self.filter_coefficient = 0.0  # a_k of the step before the next sample
        self.started = 0              # 1 once a step has passed: the next sample filters

    def _filtered(self, measured_force: float) -> float:
        """:math:`y_{f,k}` of the module docstring; the reading itself without a filter or before the first step."""
        if self.params.filter_cutoff == 0.0 or not self.started:
            return measured_force
        a = self.filter_coefficient
        return a * self.filtered_before + (1.0 - a) * measured_force

    def _voltage(self, integral: float, error: float) -> tuple[float, int]:
        p = self.params
        v_in = p.Kp * error + integral
        if p.saturate_output:
            if v_in > p.Vmax:
                return p.Vmax, 1
            if v_in < -p.Vmax:
                return -p.Vmax, -1
        return v_in, 0

    def sample(self, measured_force: float, reference) -> float:
        self.filtered = self._filtered(measured_force)
        self.error = reference[0] - self.filtered
        self.v_in, self.limited = self._voltage(self.integral, self.error)
        return self.v_in

    def advance(self, step: float) -> None:
        if self.limited * self.error <= 0.0:
            self.integral += self.params.Ki * self.error * step
        if self.params.filter_cutoff != 0.0:
            self.filtered_before = self.filtered
            self.filter_coefficient = math.exp(-2.0 * math.pi * self.params.filter_cutoff * step)
            self.started = 1

    # Continuous-time form (ehsfmu.studies.continuous): the state is the integrator alone.
    def continuous_state(self):
        if self.params.filter_cutoff != 0.0:
            raise ValueError(f"filter_cutoff = {self.params.filter_cutoff!r} Hz: the continuous-time PI has no "
                             "low-pass on F_meas; allowed value 0 there")
        return (self.integral,)

    def continuous_output(self, state, y: float, reference):
        error = reference[0] - y
        v_in, limited = self._voltage(state[0], error)
        return v_in, (error, limited)

    def continuous_rhs(self, state, y: float, reference, aux):
        error, limited = aux
        return (self.params.Ki * error if limited * error <= 0.0 else 0.0,)

    def continuous_estimate(self, state):
        return (float("nan"),) * 3
