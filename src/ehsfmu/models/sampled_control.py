r"""Sampled-data sliding-mode force control for the step it is called with (``design = 1``).

The paper's law (22) and its variants (:mod:`ehsfmu.models.control`) are continuous-time designs
evaluated at the samples: they hold only while the communication step h resolves the oil column
(:math:`\omega_0 h \ll 1`, :math:`\omega_0 \approx 2800` rad/s). Importers call a controller at
their own step, typically 0.5-2 ms, where the oil column sits near or above the Nyquist frequency
:math:`\pi/h`. This design is made for the step it is called with: the law is discretised on the
step (implicit Euler, after Acary & Brogliato 2010; Brogliato & Polyakov 2021) on the model the
step can resolve, and its model-inverse feedforward carries the tracking.

**Feedback period.** The feedback runs every M-th sample, :math:`T = Mh`, with

.. math::

    T_{osc} = \pi/\omega_0,\qquad M = \max(1, \lfloor 0.9\,T_{osc}/h \rfloor),

:math:`\omega_0^2 = \frac{k_s}{m}(1 + g_1(0))` the nominal oil column's stiffness
(:func:`ehsfmu.models.observers.oil_column_stiffness`; :math:`T_{osc}` = 1.12 ms, T = 1 ms for every
h <= 1 ms of the form 1/n ms): at :math:`T \approx T_{osc}` the oil
column sits at the feedback's Nyquist frequency, where the two-tap average
:math:`\bar v_j = (v_j + v_{j-1})/2` (a zero at :math:`z = -1`) leaves it alone, applied over the M
samples of the period as the ramp from :math:`v_{j-1}` to :math:`v_j` of that mean
(:func:`held_feedback`); it is used while
:math:`h < 1.5\,T_{osc}`. A longer step aliases the mode far below Nyquist and takes no average.

**Slow model.** Over T the force responds to the system input u as an integrator (eq. (4) with
the oil column settled): :math:`\dot F = k_v(F)\,u`, :math:`k_v = g_2/(1 + g_1)` [N/(s V)], so
over one feedback period :math:`e_{j+1} = e_j - g\,(v_j + d_j)` with :math:`g = T k_v(f)`,
:math:`e = f - F` the error to the reference model f, v the feedback part of u and d what the
feedforward misses (a parameter error).

**Sliding surface and implicit reaching law.** With the error sums
:math:`\sigma_{1,j+1} = \sigma_{1,j} + e_j`, :math:`\sigma_{2,j+1} = \sigma_{2,j} + \sigma_{1,j}`,

.. math::

    s_j = e_j + \beta_1\sigma_{1,j} + \beta_2\sigma_{2,j},\qquad \beta_1 = 2q,\ \beta_2 = q^2,
    \qquad q = \frac{T\lambda}{1 + T\lambda},

so that on :math:`s = 0` the error has the double pole :math:`1/(1 + T\lambda)`, the implicit-Euler
image of :math:`(p + \lambda)^2`. The reaching law :math:`\dot s = -\Gamma s - \rho\,\mathrm{sgn}(s)`
is discretised implicitly, the set-valued sign solved exactly:

.. math::

    s_{j+1}(1 + T\Gamma) \in s_j - T\rho\,\mathrm{Sgn}(s_{j+1})
    \iff s_{j+1} = \begin{cases} 0 & |s_j| \le T\rho \\
                   (s_j - T\rho\,\mathrm{sgn}\,s_j)/(1 + T\Gamma) & \text{otherwise,}\end{cases}

and the feedback is the input that reaches it on the slow model,
:math:`v_j = (\hat s_{j+1} - s_{j+1})/g` with the prediction
:math:`\hat s_{j+1} = (1 + \beta_1)e_j + (\beta_1 + \beta_2)\sigma_{1,j} + \beta_2\sigma_{2,j}`. Its
gains never exceed what one period can take (:math:`T\Gamma/(1 + T\Gamma) < 1`): no numerical
chattering at any step (the explicit form of the same law diverges once :math:`T\Gamma > 2`).
The nominal closed loop has the poles :math:`1/(1 + T\Gamma)` and :math:`1/(1 + T\lambda)` (twice),
all inside the unit circle for every step.

**Gains from the step** (one rule for every h, no table): :math:`\lambda = \kappa/T_d`,
:math:`\Gamma = r_\Gamma\lambda` with :math:`T_d = T + 4\zeta_v/\omega_v` the feedback's delay
(the period, plus twice the low-frequency lag :math:`2\zeta_v/\omega_v` of a modelled servo valve of
bandwidth :math:`\omega_v` and damping :math:`\zeta_v`, ``valve_bandwidth`` > 0: the valve's phase
lag grows faster than a delay's towards its bandwidth), :math:`\kappa` = ``sampled_bandwidth`` (0.2),
:math:`r_\Gamma` = ``reaching_ratio`` (2).

**Feedforward.** The inversion of the nominal model (4) along the reference model at the middle of
the coming step (the held value's average effect), as the law (22) on a perfect estimate:

.. math::

    u_{ff} = \frac{f^{(3)} + \frac cm\ddot f + \frac{k_s}{m}(1 + g_1(f))\dot f}{\frac{k_s}{m}g_2(f)}
             + \frac{2\zeta_v}{\omega_v}\,\frac{\ddot f}{k_v} + \frac{1}{\omega_v^2}\frac{f^{(3)}}{k_v},

the last two terms the inversion of a modelled valve (absent when ``valve_bandwidth`` = 0). The
reference model :math:`f = y_d + \delta` starts at the first measured force and joins the reference
with the triple pole :math:`-3a`: :math:`\delta^{(3)} = -3(3a)\ddot\delta - 3(3a)^2\dot\delta - (3a)^3\delta`
(:func:`start_transient_rhs`), from :math:`\delta = (F(0) - y_d(0), -\dot y_d(0), -\ddot y_d(0))`. The
deviation decays on its own, so after the start f is the reference sample itself, never a filtered
copy that lags (a reference model driven by the held reference lags it by its Taylor error,
3.7e-3 N on Fig. 6 at 1 ms), and the start needs no step in the error.

**Voltage.** :math:`u = u_{ff} + \bar v` (the averaged feedback of the sample); :math:`V_{in} = u/\gamma` while :math:`\dot f < 0`, u
otherwise, clipped to :math:`\pm V_{max}` with ``saturate_output``. Anti-windup: the sums
:math:`\sigma` stop while the held voltage sits at the limit and the error pushes further.

**Reference derivatives** (``reference_derivatives``): 1 uses the inputs dF_ref .. d3F_ref;
2 estimates them from the last four samples of F_ref by Newton's backward differences (exact for a
cubic), for hosts that connect only F_ref; 0 (default) estimates them until any of the three
inputs is non-zero, then uses the inputs.

**A told sensor** (``sensor_noise`` :math:`\sigma` > 0 or ``measurement_delay`` d > 0; with both zero
none of this runs and the design is the one above, bit for bit). The reading is
:math:`y_k = F_{k-d} + n_k`, :math:`n_k` white of standard deviation :math:`\sigma` (quantization
included). A steady-state Kalman filter on the slow model at the samples estimates the force, a
force-rate error b (what the model misses: a parameter error, the oil column, friction) and its slope c:

.. math::

    F_{k+1} = F_k + h\,(r_k + b_k),\qquad b_{k+1} = b_k + h\,c_k,\qquad c_{k+1} = c_k + w_k,\qquad
    r_k = k_v(\hat F_k)\,u_k,

with :math:`u_k` the system input the plant gets (after the limit). With :math:`\mathrm{var}\,n = 1`
and :math:`\mathrm{var}\,w = \omega_f^6h^2` (the continuous filter's poles then lie on a circle of
radius :math:`\omega_f`) the gains :math:`(k_F, k_b, k_c)` solve the discrete Riccati equation,
iterated once at the first step (:func:`estimator_gains`). The bandwidth balances the noise bound
:math:`\sigma\sqrt{\omega_f h}` against the drift bound :math:`D/\omega_f^3` of a force-rate error
whose second derivative is D = ``disturbance_drift`` (320 N/s³ for 20 % of Fig. 3's rate):

.. math::

    \omega_f = \min\Big(\big(\tfrac{6D}{\sigma\sqrt h}\big)^{2/7},\ \frac{0.1}{T}\Big)
    \qquad(0.1/T\ \text{when}\ \sigma = 0;\ :func:`estimator_bandwidth`).

Each sample updates the estimate at the reading's instant, :math:`\hat z \leftarrow \hat z^- +
k\,(y_k - \hat F^-)`, and predicts over the delay with the d inputs applied since,
:math:`\hat F_{now} = \hat F + h\sum (r_i + \hat b_i)` (:meth:`SampledHOSMC._estimate`); the law
above runs on :math:`e = f - \hat F_{now}`, so the plant's true force tracks, not the delayed reading.
The surface's pole is no faster than the estimator, :math:`\lambda = \min(\kappa/T_d, \omega_f)`
(:func:`estimator_limited_gains`): beyond :math:`\omega_f` the feedback would only pass the noise on to
the valve. What remains is the estimation error: on an exact model about
:math:`\sigma\sqrt{\omega_f h}` in standard deviation, about four times that at its worst over 8 s.
Measured at 1 ms (benchmarks/bench_sensor_design.py, docs/sampled-data-control.md; true max error after
2 s, fig3/fig6, three noise seeds): 0.40 N at σ = 0.5 N and 1.2 N at σ = 2 N on the paper's plant (the PI
tuned for a perfect sensor: 1.30 and 4.3 N, with 10-40 times the valve travel), 6.8e-4 N with two
samples of delay (the PI 3.0 N). Where it does not win by 3: a 16-bit ADC alone (0.37 against 0.78 N:
quantization of a slowly moving force is not white), σ = 0.5 N at 2 ms (1/2.6), and the realistic
actuator against a PI retuned for the noise (about 1/1.9: the slow model lacks its orifices and friction).

**Observer.** The high-gain observer (8) (or (34) with ``observer = 1``) runs beside the law with
the applied input and the held sample, as in :class:`ehsfmu.models.control.HOSMC`: its estimate is
the FMU's ``xhat1..3``; the law does not use it. The FMU's ``s`` is :math:`\lambda^2 s_j` [N/s²].
"""
from __future__ import annotations

import math

from .control import HOSMC, predict_reference
from .integrators import rk4_advance, substeps
from .observers import chain_observer_gains, high_gain_observer_gains, high_gain_observer_rhs, \
    oil_column_stiffness, uncertain_observer_rhs
from .parameters import ControllerParameters
from .plant import coupling_gains

__all__ = ["VALIDATED_STEPS", "start_transient_rhs", "feedback_schedule", "implicit_gains", "implicit_reaching", "slow_gain",
           "feedforward", "held_feedback", "backward_derivatives", "SampledHOSMC", "controller_model", "step_warning",
           "controller_step_warning", "told_sensor", "estimator_limited_gains", "estimator_bandwidth", "estimator_gains", "ESTIMATOR_CAP",
           "RICCATI_ITERATIONS"]

#: Communication steps [s] over which each form was shown to hold (ehsfmu.studies.rate: it tracks, no
#: failure, no chatter on the nominal cases, the ±20 % draws and the realistic actuator; the paper's
#: law, whose start exceeds ±10 V, where it tracks the nominal scenarios): by ``design``, and for
#: ``design = 0`` by ``disturbance_rejection``.
VALIDATED_STEPS = {"sampled-data": (1e-4, 2e-3), "paper": (0.0, 1e-4), "integral": (0.0, 2e-4),
                   "extended-state observer": (0.0, 2e-4)}
#: The force estimator's bandwidth at most this over the feedback period [1].
ESTIMATOR_CAP = 0.1
#: Iterations of the discrete Riccati equation at most (the gains converge long before).
RICCATI_ITERATIONS = 200000


def start_transient_rhs(t: float, deviation, pole: float) -> tuple[float, float, float]:
    r"""Right-hand side of the reference model's deviation :math:`\delta = f - y_d`: a triple pole at ``-pole``."""
    d0, d1, d2 = deviation
    return (d1, d2, -pole * (3.0 * d2 + pole * (3.0 * d1 + pole * d0)))


def feedback_schedule(step: float, p: ControllerParameters) -> tuple[int, float, bool]:
    """``(M, T, averaging)``: samples per feedback period, the period [s], whether the two-tap average runs."""
    oscillation = math.pi / math.sqrt(oil_column_stiffness(p.nominal))
    # the longest period within 0.9 T_osc: the draws' oil columns (390-650 Hz over ±20 %) stay clear of the
    # average's zero where they would meet the period's Nyquist frequency (at T = 1.2 ms one of 100 draws rings)
    samples = max(1, math.floor(0.9 * oscillation / step))
    return samples, samples * step, step < 1.5 * oscillation


def implicit_gains(period: float, p: ControllerParameters) -> tuple[float, float, float, float]:
    """``(beta1, beta2, Gamma, lambda)`` of the surface and the reaching law for feedback period ``period``."""
    delay = period
    if p.valve_bandwidth > 0.0:
        # twice the valve's low-frequency lag 2*zeta/w: counted once, the loop rings at the HF actuator's
        # velocity reversals (0.25 N, TV 1.7x the need on Fig. 3 at 1 ms); twice, 0.17 N within the need
        delay = delay + 4.0 * p.valve_damping / p.valve_bandwidth
    lam = p.sampled_bandwidth / delay
    q = period * lam / (1.0 + period * lam)
    return 2.0 * q, q * q, p.reaching_ratio * lam, lam


def estimator_limited_gains(period: float, bandwidth: float, p: ControllerParameters
                            ) -> tuple[float, float, float, float]:
    """:func:`implicit_gains` with the surface's pole no faster than the force estimator's ``bandwidth``."""
    beta1, beta2, Gamma, lam = implicit_gains(period, p)
    if lam <= bandwidth:
        return beta1, beta2, Gamma, lam
    q = period * bandwidth / (1.0 + period * bandwidth)
    return 2.0 * q, q * q, p.reaching_ratio * bandwidth, bandwidth


def implicit_reaching(s: float, period: float, Gamma: float, rho: float) -> float:
    """:math:`s_{j+1}` of the implicit Euler step of :math:`\\dot s = -\\Gamma s - \\rho\\,\\mathrm{sgn}(s)`."""
    dead = period * rho
    if abs(s) <= dead:
        return 0.0
    reduced = s - dead if s > 0.0 else s + dead
    return reduced / (1.0 + period * Gamma)


def slow_gain(force: float, nominal) -> float:
    """:math:`k_v(F) = g_2/(1 + g_1)` [N/(s V)]: the force rate per volt once the oil column has settled."""
    g1_, g2_ = coupling_gains(force, nominal)
    return g2_ / (1.0 + g1_)


def feedforward(model, p: ControllerParameters) -> float:
    """System input :math:`u_{ff}` inverting the nominal model (and a modelled valve) along ``model``.

    ``model`` is :math:`(f, \\dot f, \\ddot f, f^{(3)})`.
    """
    nominal = p.nominal
    f0, f1, f2, f3 = model
    ks_m = nominal.ks / nominal.m
    g1_, g2_ = coupling_gains(f0, nominal)
    u = (f3 + nominal.c / nominal.m * f2 + ks_m * (1.0 + g1_) * f1) / (ks_m * g2_)
    if p.valve_bandwidth > 0.0:
        kv = g2_ / (1.0 + g1_)
        w = p.valve_bandwidth
        u = u + (2.0 * p.valve_damping / w * f2 + f3 / (w * w)) / kv
    return u


def backward_derivatives(samples, step: float) -> tuple[float, float, float, float]:
    """The newest sample and its three derivatives from the last four samples (newest first).

    Newton's backward differences: exact for a cubic.
    """
    r0, r1, r2, r3 = samples
    d1 = r0 - r1
    d2 = r0 - 2.0 * r1 + r2
    d3 = r0 - 3.0 * r1 + 3.0 * r2 - r3
    return (r0, (d1 + 0.5 * d2 + d3 / 3.0) / step, (d2 + d3) / (step * step), d3 / (step * step * step))


def held_feedback(latest: float, previous: float, within: int, samples: int) -> float:
    """The averaged feedback over sample ``within`` (0 .. M-1) of a feedback period of ``samples`` samples.

    The ramp from :math:`v_{j-1}` to :math:`v_j` across the period, at the middle of the sample: over the
    period it averages to the two-tap average :math:`(v_j + v_{j-1})/2` (its value when M = 1), and its
    steps are :math:`(v_j - v_{j-1})/M`, not the period's whole correction at once (held, that correction
    against the feedforward's ramp draws a sawtooth: TV(Vin) 1.6x the need on some draws at 0.1 ms).
    """
    return previous + (latest - previous) * ((within + 0.5) / samples)


def told_sensor(p: ControllerParameters) -> bool:
    """Whether the design is told a sensor other than a perfect one (``sensor_noise`` or ``measurement_delay``)."""
    return p.sensor_noise > 0.0 or p.measurement_delay > 0


def estimator_bandwidth(step: float, p: ControllerParameters) -> float:
    """:math:`\\omega_f` [rad/s] of the force estimator: the noise bound against the drift bound, capped."""
    period = feedback_schedule(step, p)[1]
    cap = ESTIMATOR_CAP / period
    if p.sensor_noise <= 0.0:
        return cap
    balanced = (6.0 * p.disturbance_drift / (p.sensor_noise * math.sqrt(step))) ** (2.0 / 7.0)
    return balanced if balanced < cap else cap


def estimator_gains(step: float, bandwidth: float) -> tuple[float, float, float]:
    """``(k_F, k_b, k_c)``: the steady-state Kalman gains of the force estimator at ``step`` for ``bandwidth``.

    The discrete Riccati equation of the model :math:`F_{k+1} = F_k + h(r_k + b_k)`,
    :math:`b_{k+1} = b_k + hc_k`, :math:`c_{k+1} = c_k + w_k`, :math:`y_k = F_k + n_k` with
    :math:`\\mathrm{var}\\,n = 1`, :math:`\\mathrm{var}\\,w = \\omega_f^6h^2`, iterated from
    :math:`P = \\mathrm{diag}(1, 0, 0)` until the gains stop changing.
    """
    q = bandwidth * bandwidth * bandwidth * step
    q = q * q
    h = step
    # the prior's covariance, upper triangle; first: the force known to the reading's noise
    p11, p12, p13, p22, p23, p33 = 1.0, 0.0, 0.0, 0.0, 0.0, q
    k1, k2, k3 = 0.0, 0.0, 0.0
    for _ in range(RICCATI_ITERATIONS):
        innovation = p11 + 1.0
        n1, n2, n3 = p11 / innovation, p12 / innovation, p13 / innovation
        m11, m12, m13 = p11 - n1 * p11, p12 - n1 * p12, p13 - n1 * p13
        m22, m23, m33 = p22 - n2 * p12, p23 - n2 * p13, p33 - n3 * p13
        p11 = m11 + h * (2.0 * m12 + h * m22)
        p12 = (m12 + h * m22) + h * (m13 + h * m23)
        p13 = m13 + h * m23
        p22 = (m22 + h * m23) + h * (m23 + h * m33)
        p23 = m23 + h * m33
        p33 = m33 + q
        if abs(n1 - k1) <= 1e-15 * n1 and abs(n2 - k2) <= 1e-15 * abs(n2) and abs(n3 - k3) <= 1e-15 * abs(n3):
            return n1, n2, n3
        k1, k2, k3 = n1, n2, n3
    return k1, k2, k3


def step_warning(step: float, p: ControllerParameters) -> str | None:
    """The warning an FMU logs when ``step`` lies outside the range where the selected form was shown to hold."""
    if p.design == 1:
        form = "sampled-data"
    else:
        form = {0: "paper", 1: "integral", 2: "extended-state observer"}[p.disturbance_rejection]
    low, high = VALIDATED_STEPS[form]
    if low <= step * (1.0 + 1e-9) and step <= high * (1.0 + 1e-9):
        return None
    shown = f"{low:g} .. {high:g} s" if low > 0.0 else f"up to {high:g} s"
    return (f"communication step size = {step!r} s lies outside the range where this controller form "
            f"({form}) was shown to hold: {shown}")


def controller_step_warning(step: float, model) -> str | None:
    """The warning an FMU logs after a step of ``model`` (:class:`HOSMC` or :class:`SampledHOSMC`).

    For the sampled-data design, a step other than its first: the feedback period, the implicit gains,
    the mid-step feedforward and the backward differences stay those of the first step (made for it,
    :meth:`SampledHOSMC.advance`), so a host that changes its step is told. Else :func:`step_warning`.
    """
    first = getattr(model, "step", 0.0) if model.params.design == 1 else 0.0
    if first > 0.0 and abs(step - first) > 1e-9 * first:
        return (f"communication step size = {step!r} s differs from the first, {first!r} s, which the sampled-data "
                "design made its feedback period, gains and derivative estimates for: they stay the first "
                "step's (initialize the FMU again to change the step)")
    return step_warning(step, model.params)


class SampledHOSMC:
    """The sampled-data design of the module docstring as a stepping controller.

    The same protocol as :class:`ehsfmu.models.control.HOSMC`: :meth:`sample` at each sampling
    instant with the measured force and the reference (returns and holds the valve voltage),
    then :meth:`advance` over the following step. Every attribute is an immutable value (floats,
    ints, tuples), so a shallow copy of the instance is a snapshot.
    """

    def __init__(self, params: ControllerParameters):
        self.params = params
        if params.observer == 0:
            self.gains = high_gain_observer_gains(params.eps, params.nominal)
            self.observer_rhs = high_gain_observer_rhs
        else:
            self.gains = chain_observer_gains(params.eps)
            self.observer_rhs = uncertain_observer_rhs
        self.reset()

    def reset(self) -> None:
        p = self.params
        n = p.nominal
        x0 = (p.xhat1_0, p.xhat2_0, p.xhat3_0)
        self.estimate = x0 if p.observer == 0 else (x0[0], x0[1], (n.ks * (x0[2] - x0[0]) - n.c * x0[1]) / n.m)
        self.v_in = 0.0
        self.s = 0.0
        self.u_applied = 0.0
        self.measurement = x0[0]
        self.samples = 0          # samples taken since the start
        self.step = 0.0           # the communication step, fixed by the first advance
        self.history = (0.0, 0.0, 0.0)  # the three previous F_ref samples, newest first
        self.derivatives_seen = 0
        self.deviation = (0.0, 0.0, 0.0)  # f - y_d and its two derivatives
        self.sums = (0.0, 0.0)
        self.feedback = 0.0       # v_j, held over the feedback period
        self.previous_feedback = 0.0
        self.limited = 0
        # the force estimator (a told sensor): its gains (set by the first advance), its estimate of the force
        # and the force-rate error at the reading's instant, and the slow model's force rates k_v u of the
        # last d + 1 samples (newest first)
        self.estimator = (0.0, 0.0, 0.0)
        self.filtered = (0.0, 0.0, 0.0)
        self.rates = (0.0,) * (p.measurement_delay + 1)
        self.force_estimate = x0[0]

    def state_estimate(self) -> tuple[float, float, float]:
        """:math:`(\\hat F, \\hat{\\dot F}, \\hat F_h)` of the observer."""
        p = self.params
        if p.observer == 0:
            return self.estimate
        n = p.nominal
        q1, q2, q3 = self.estimate
        return (q1, q2, q1 + (n.m * q3 + n.c * q2) / n.ks)

    def _reference(self, reference, seen: int) -> tuple[float, float, float, float]:
        """The reference and its derivatives as ``reference_derivatives`` selects (``seen``: a derivative input
        has been non-zero, this sample included)."""
        p = self.params
        if p.reference_derivatives == 1 or (p.reference_derivatives == 0 and seen):
            return tuple(reference)
        r0 = reference[0]
        if self.samples < 3 or self.step <= 0.0:
            return (r0, 0.0, 0.0, 0.0)
        return backward_derivatives((r0, *self.history), self.step)

    def _estimate(self, reading: float) -> tuple[tuple[float, float, float], float]:
        """``((F, b, c) at the reading's instant, F now)``: the estimator's update with ``reading``, then its
        prediction over the delay with the inputs applied since."""
        if self.samples == 0 or self.step <= 0.0:
            return (reading, 0.0, 0.0), reading
        h, delay = self.step, self.params.measurement_delay
        gain_force, gain_drift, gain_slope = self.estimator
        force, drift, slope = self.filtered
        force, drift = force + h * (self.rates[delay] + drift), drift + h * slope
        innovation = reading - force
        estimate = (force + gain_force * innovation, drift + gain_drift * innovation, slope + gain_slope * innovation)
        force, drift, slope = estimate
        for rate in reversed(self.rates[:delay]):  # the inputs since the reading's instant, oldest first
            force, drift = force + h * (rate + drift), drift + h * slope
        return estimate, force

    def _feedback(self, error: float, force: float) -> tuple[float, tuple[float, float], float]:
        """``(v_j, sums after the period, s_j)`` of the implicit law at a feedback instant."""
        p = self.params
        period = feedback_schedule(self.step, p)[1]
        if told_sensor(p):
            beta1, beta2, Gamma, lam = estimator_limited_gains(period, estimator_bandwidth(self.step, p), p)
        else:
            beta1, beta2, Gamma, lam = implicit_gains(period, p)
        sigma1, sigma2 = self.sums
        s = error + beta1 * sigma1 + beta2 * sigma2
        predicted = (1.0 + beta1) * error + (beta1 + beta2) * sigma1 + beta2 * sigma2
        target = implicit_reaching(s, period, Gamma, p.implicit_switching_gain)
        v = (predicted - target) / (period * slow_gain(force, p.nominal))
        # anti-windup: no summing while the held voltage is at the limit and the error pushes further
        sums = self.sums if self.limited * error > 0.0 else (sigma1 + error, sigma2 + sigma1)
        return v, sums, lam * lam * s

    def sample(self, measured_force: float, reference) -> float:
        """Sample the measured force and the reference; returns and holds the valve voltage.

        Every new value is computed first and stored at the end, so a numerical failure leaves
        the controller as it was.
        """
        p = self.params
        nominal = p.nominal
        seen = self.derivatives_seen or (reference[1] != 0.0 or reference[2] != 0.0 or reference[3] != 0.0)
        seen = 1 if seen else 0
        ref = self._reference(reference, seen)
        deviation = self.deviation if self.samples else (measured_force - ref[0], -ref[1], -ref[2])
        pole = 3.0 * p.a
        model = (ref[0] + deviation[0], ref[1] + deviation[1], ref[2] + deviation[2],
                 ref[3] + start_transient_rhs(0.0, deviation, pole)[2])
        filtered, force = self.filtered, measured_force
        if told_sensor(p):
            filtered, force = self._estimate(measured_force)
        error = model[0] - force
        feedback, previous, sums, s = self.feedback, self.previous_feedback, self.sums, self.s
        applied = feedback
        if self.step > 0.0:
            samples, _, averaging = feedback_schedule(self.step, p)
            within = self.samples % samples
            if within == 0:
                previous = feedback
                feedback, sums, s = self._feedback(error, model[0])
            applied = held_feedback(feedback, previous, within, samples) if averaging else feedback
        half = 0.5 * self.step
        at_mid = predict_reference(model, half)
        u = feedforward(at_mid, p) + applied
        wanted = u / nominal.gamma if at_mid[1] < 0.0 else u
        v_in = wanted
        if p.saturate_output:
            v_in = p.Vmax if wanted > p.Vmax else (-p.Vmax if wanted < -p.Vmax else wanted)
        # The observer and the force estimator must see the input the plant gets, after the limit.
        u_applied = v_in * nominal.gamma if at_mid[1] < 0.0 else v_in
        rates = self.rates
        if told_sensor(p):
            rates = (slow_gain(force, nominal) * u_applied, *rates[:-1])
        # everything computed: store
        self.derivatives_seen = seen
        self.deviation = deviation
        self.feedback, self.previous_feedback, self.sums, self.s = feedback, previous, sums, s
        self.limited = 1 if v_in < wanted else (-1 if v_in > wanted else 0)
        self.measurement = measured_force
        self.history = (reference[0], *self.history[:2])
        self.samples = self.samples + 1
        self.v_in = v_in
        self.u_applied = u_applied
        self.filtered, self.force_estimate, self.rates = filtered, force, rates
        return v_in

    def advance(self, step: float) -> None:
        """Integrate the reference model and the observer over ``step`` (the held sample and input)."""
        p = self.params
        n = substeps(step, p.max_step)
        deviation = rk4_advance(start_transient_rhs, self.deviation, step, n, (3.0 * p.a,))
        estimate = rk4_advance(self.observer_rhs, self.estimate, step, n,
                               (self.measurement, self.u_applied, p.nominal, self.gains))
        estimator = self.estimator
        if self.step == 0.0 and told_sensor(p):
            estimator = estimator_gains(step, estimator_bandwidth(step, p))
        self.deviation = deviation
        self.estimate = estimate
        if self.step == 0.0:
            self.step = step
            self.estimator = estimator


def controller_model(params: ControllerParameters):
    """The controller that ``params.design`` selects: :class:`HOSMC` (0) or :class:`SampledHOSMC` (1)."""
    return SampledHOSMC(params) if params.design == 1 else HOSMC(params)
