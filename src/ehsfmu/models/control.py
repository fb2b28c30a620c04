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
samples the measured force, holds the voltage over the step, and integrates the
observer over the step with the held input and the held measurement sample.

**Uncertain system**, eq. (32)-(37): with ``observer = 1`` the estimate is
:math:`\hat q` of observer (34) and the law (37) is (22) with :math:`\hat z = \hat q`
(the dots over :math:`\hat e_{q2}, \hat e_{q3}` in the paper are typos; :math:`\Gamma\hat s`
means :math:`\Gamma\hat s_q`).

**Sampling compensation** (beyond the paper, off by default). A co-simulation holds
the voltage over each communication step h: the plant sees the law's value from the
start of the step, on average h/2 late, which costs a tracking error proportional to
h. With ``sampling_compensation`` the law is evaluated on the observer's prediction
of the state at the middle of the coming step (one RK4 step of the observer over h/2
with the held input and the new measurement sample) and on the reference at that
time (Taylor expansion with its three derivatives), so the held value is the
continuous law's mid-step value. The step is taken as the last communication step.

Disturbance rejection (``disturbance_rejection``, beyond the paper)
--------------------------------------------------------------------

``disturbance_rejection = 0`` (default) is the paper's law above, unchanged. Why it rejects
nothing: with :math:`\omega_h^2 = \frac{k_s}{m}(1 + g_1)`, :math:`b = \frac{k_s}{m}g_2` and
:math:`z_2 = \dot y_d - e_2`, :math:`z_3 = \ddot y_d - e_3`, law (22) reads

.. math::

    b\,u = y_d^{(3)} + \omega_h^2\dot y_d + \tfrac cm\ddot y_d
         + (a^2 - \omega_h^2)\,\hat e_2 + (2a - \tfrac cm)\,\hat e_3 + \Gamma\hat s :

its gain on the force-rate error is :math:`a^2 - \omega_h^2 \approx -7.8\cdot10^6\ \mathrm{s^{-2}}`, a
positive feedback that cancels the oil column's stiffness exactly. When the plant's
:math:`\omega_h^2/b` (the inverse of the flow gain :math:`k_v = b/\omega_h^2`, about 181 N/(s V)) differs
by :math:`\delta`, the cancellation leaves :math:`\delta\,\omega_h^2` in the error dynamics
:math:`p^3 + (2a + \Gamma)p^2 + (a^2 + 2a\Gamma + \delta\omega_h^2)p + a^2\Gamma`: against
:math:`a^2 + 2a\Gamma = 2\cdot10^4` a 20 % error (:math:`1.6\cdot10^6`) moves the slow poles to a
fraction of a rad/s, or across the axis. Its feedback on the force error is
:math:`a^2\Gamma/b = 7\cdot10^{-5}` V/N (the industrial PI: 0.136 V/N). An integral term or a
disturbance estimate on the paper's surface inherits this: its lumped disturbance
:math:`\delta\,\omega_h^2 z_2` is a stiff state feedback, not a slow signal.

Both variants therefore keep the construction of (14)-(16), :math:`u = u_{eq} + w(s)/b` with
:math:`\dot s = -w(s)` on the model, on a **stiffness-matched** surface whose coefficient of
:math:`e_1` is the nominal oil column's own stiffness at L = 0,
:math:`c_1 = \omega_0^2 = \frac{k_s}{m}(1 + g_1(0))`
(:func:`ehsfmu.models.observers.oil_column_stiffness`), so that the equivalent control has the gain
:math:`c_1 - \omega_h^2(\hat z_1) \approx 0` on :math:`\hat e_2` (1.4 % of :math:`\omega_0^2` at 1200 N):
nothing stiff is cancelled, and a parameter error only scales error-proportional terms. The
errors are taken to a **reference model** :math:`f` (value and two derivatives) that follows
the reference with the paper's tracking pole tripled,

.. math::

    f^{(3)} = y_d^{(3)} + 3a(\ddot y_d - \ddot f) + 3a^2(\dot y_d - \dot f) + a^3(y_d - f),\qquad
    f(0) = \hat z(0),

so that the transient starts with zero error and :math:`c_1` never multiplies the initial 1200 N
(nominal peak 20.3 V, paper's law 25.0 V); :math:`\hat e_i = f^{(i-1)} - \hat z_i`.

**1 = integral sliding surface.** :math:`s = \hat e_3 + c_2\hat e_2 + c_1\hat e_1 + c_0\sigma` with
:math:`\dot\sigma = f - y` (the *measured* force), so on :math:`s = 0` the error obeys
:math:`(p^3 + c_2p^2 + c_1p + c_0)\,\sigma = 0`. Poles placed at :math:`-\lambda` and an oil-column pair
of damping :math:`\zeta`: :math:`(p + \lambda)(p^2 + 2\zeta\Omega p + \Omega^2)` with the constraint
:math:`c_1 = \Omega^2 + 2\zeta\Omega\lambda = \omega_0^2`, hence

.. math::

    \Omega = \sqrt{\zeta^2\lambda^2 + \omega_0^2} - \zeta\lambda,\qquad c_2 = \lambda + 2\zeta\Omega,\qquad
    c_0 = \lambda\,\Omega^2 .

The law (the derivation of (14)-(16) on this surface, :math:`\dot s = -w(s)` on the model):

.. math::

    u = \frac{1}{b(\hat z_1)}\Big[c_1\hat e_2 + c_2\hat e_3 + f^{(3)} + \omega_h^2(\hat z_1)\hat z_2
        + \tfrac cm\hat z_3 + c_0\,(f - y) + w(s)\Big].

Nominal closed-loop poles (true state, linearised at L = 0, :math:`w = \Gamma s`):
:math:`-\Gamma`, :math:`-\lambda`, :math:`-\zeta\Omega \pm j\Omega\sqrt{1 - \zeta^2}`, the reference
model's triple :math:`-a`, and the observer's. With the defaults (:math:`\lambda = 30`,
:math:`\zeta = 0.7`, :math:`\Gamma = 1000`, a = 10): :math:`-1000,\ -30,\ -1947 \pm 1986j,\ -10\,(\times3)`.
A constant matched or mismatched disturbance leaves :math:`\dot\sigma = 0`, i.e. :math:`y = f`
exactly. Feedback on the force error: :math:`(c_0 + \Gamma c_1)/b \approx 5.5` V/N; the integral
:math:`\Gamma c_0/b`.

**2 = extended-state observer** (after [21]). Observer (8) (or (34) with ``observer = 1``) extended
by the lumped disturbance :math:`\hat d` [N/s³] of eq. (33) on :math:`\dddot F`
(:func:`ehsfmu.models.observers.extended_observer_rhs`): on the chain coordinates
:math:`\dot{\hat q}_3 = \ldots + \hat d + \ell_3\nu`, :math:`\dot{\hat d} = \ell_4\nu`. Its error poles:
the model's own oil-column pair (left as it is, as observer (8) leaves it), :math:`-\omega_1` and
:math:`-\omega_d`; matching :math:`p^4 + (c/m + \ell_1)p^3 + (\omega_0^2 + \frac cm\ell_1 + \ell_2)p^2
+ (\omega_0^2\ell_1 + \frac cm\ell_2 + \ell_3)p + \ell_4` with
:math:`(p^2 + \frac cm p + \omega_0^2)(p + \omega_1)(p + \omega_d)` gives

.. math::

    \ell = (\omega_1 + \omega_d,\ \omega_1\omega_d,\ 0,\ \omega_0^2\omega_1\omega_d).

The surface has no integral, :math:`s = \hat e_3 + c_2\hat e_2 + c_1\hat e_1` with
:math:`p^2 + c_2p + c_1 = p^2 + 2\zeta\omega_0 p + \omega_0^2` (the oil column's pair, damped to
:math:`\zeta`), and the law cancels the estimate:
:math:`u = \frac{1}{b}[c_1\hat e_2 + c_2\hat e_3 + f^{(3)} + \omega_h^2\hat z_2 + \frac cm\hat z_3 - \hat d + w(s)]`.
Nominal poles: :math:`-\Gamma`, :math:`-\zeta\omega_0 \pm j\omega_0\sqrt{1-\zeta^2}` (:math:`-1962 \pm 2001j`),
:math:`-a\,(\times3)`, and the observer's :math:`-\omega_1, -\omega_d` and oil-column pair
(:math:`-41.7 \pm 2802j`). A constant disturbance is estimated
exactly (:math:`\dot{\hat d} = \ell_4\nu` integrates the innovation) and cancelled.

**Tuning rule** (once, on the paper's nominal plant; :func:`tuning_rule`): :math:`\zeta = 0.7`,
:math:`\lambda = \omega_d = 3a` (30 rad/s: three times the paper's tracking pole, a third of the
observer's :math:`1/\varepsilon`), :math:`\omega_1 = 1/\varepsilon` (100 rad/s); Γ, a, ε the paper's.
The defaults of :class:`ehsfmu.models.parameters.ControllerParameters` are this rule at
:math:`\varepsilon = 0.01`, a = 10. Faster integral poles are better on the paper's plant and worse
on :class:`ehsfmu.models.plant_hf.PlantHF`, whose 100 Hz valve the controller does not model
(λ = 300 oscillates at 60 Hz there); the extended observer is the more sensitive of the two to
the HF plant's leakage.

**Sampled form.** As HOSMC's, plus: the reference model is integrated over each step (RK4, sub-steps
of at most ``max_step``) with the reference Taylor-predicted from its sample; with
``interpolate_measurement`` (default) the observer is integrated over the step only when the
next sample arrives, with the measurement interpolated linearly between the two samples
(first-order hold) and the input held, and :math:`\sigma` by the trapezoidal rule; without it, as
the paper's observer, with the sample held and :math:`\sigma` by the rectangle rule. The
extended observer needs the interpolation (held sample: 0.02 N on Fig. 3 instead of 6e-4).
The variants damp the oil-column mode by feedback, so the step must resolve it: h < 1/ω0
(3.6e-4 s for the paper's actuator; measured: 3.5e-4 s runs, 4e-4 s diverges); with
``sampling_compensation`` (the prediction above, applied to the estimate, the reference model
and σ) only h ≤ 1.5e-4 s.

**Anti-windup** (``saturate_output``). Variant 1: conditional integration, σ is frozen over a step
whose held voltage sits at ±Vmax while the error pushes further into the limit. Variant 2: the
extended observer is driven by the voltage after the limit, so :math:`\hat d` never winds up. The
reference model is open loop and does not wind up.

**Continuous-time form** (:mod:`ehsfmu.studies.continuous`): the state is the estimate (and
:math:`\hat d`), σ (variant 1) and the reference model, the law evaluated at every instant.
"""
from __future__ import annotations

import math

from .integrators import rk4_advance, rk4_timed, substeps
from .observers import (chain_observer_gains, extended_observer_gains, extended_observer_rhs,
                        extended_uncertain_observer_rhs, high_gain_observer_gains, high_gain_observer_rhs,
                        oil_column_stiffness, uncertain_observer_rhs)
from .parameters import ControllerParameters
from .plant import coupling_gains

__all__ = ["estimate_in_x", "switching_term", "sliding_mode_control", "sliding_mode_control_q", "predict_reference",
           "valve_voltage", "tuning_rule", "surface_gains", "model_jerk", "reference_model_rhs", "robust_law",
           "HOSMC"]


def switching_term(s: float, p: ControllerParameters) -> float:
    """The switching term :math:`w(s)` for the law chosen in ``p.switching``."""
    if p.switching == 0:
        return p.Gamma * s
    if p.switching == 1:
        return p.switching_gain * (1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0))
    ratio = s / p.boundary_layer
    return p.switching_gain * (1.0 if ratio > 1.0 else (-1.0 if ratio < -1.0 else ratio))


def _law(z1: float, z2: float, z3: float, reference, p: ControllerParameters) -> tuple[float, float]:
    nominal = p.nominal
    r, dr, d2r, d3r = reference
    a = p.a
    ks_m = nominal.ks / nominal.m
    c_m = nominal.c / nominal.m
    e2 = dr - z2
    e3 = d2r - z3
    s = a * a * (r - z1) + 2.0 * a * e2 + e3
    g1_, g2_ = coupling_gains(z1, nominal)
    bracket = (a * a * e2 + 2.0 * a * e3 + d3r + ks_m * (1.0 + g1_) * z2 + c_m * z3
               + switching_term(s, p))
    return bracket / (ks_m * g2_), s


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
    z3 = (nominal.ks * (x3 - x1) - nominal.c * x2) / nominal.m
    return _law(x1, x2, z3, reference, p)


def sliding_mode_control_q(qhat, reference, p: ControllerParameters) -> tuple[float, float]:
    """Law (37) on the chain estimate :math:`\\hat q` of observer (34): law (22) with :math:`\\hat z = \\hat q`."""
    return _law(qhat[0], qhat[1], qhat[2], reference, p)


def predict_reference(reference, dt: float):
    """The reference ``dt`` later, by its third-order Taylor expansion."""
    r, dr, d2r, d3r = reference
    return (r + dt * (dr + 0.5 * dt * (d2r + dt * d3r / 3.0)),
            dr + dt * (d2r + 0.5 * dt * d3r),
            d2r + dt * d3r,
            d3r)


def valve_voltage(u: float, rate_estimate: float, p: ControllerParameters) -> float:
    """Valve voltage for system input ``u``, by the sign of the estimated force rate."""
    v_in = u / p.nominal.gamma if rate_estimate < 0.0 else u
    if p.saturate_output:
        limit = p.Vmax
        return limit if v_in > limit else (-limit if v_in < -limit else v_in)
    return v_in


def estimate_in_x(estimate, p: ControllerParameters) -> tuple[float, float, float]:
    """The observer's estimate in the plant coordinates :math:`(F, \\dot F, F_h)`.

    For observer (34) this inverts eq. (32) with :math:`d_1 = 0`, so the third
    component also carries :math:`(m/k_s)\\,d_1`.
    """
    if p.observer == 0:
        return tuple(estimate)
    n = p.nominal
    q1, q2, q3 = estimate
    return (q1, q2, q1 + (n.m * q3 + n.c * q2) / n.ks)


# ---- disturbance-rejecting variants (disturbance_rejection 1 and 2, module docstring) -------

def tuning_rule(eps: float, a: float) -> dict:
    """The variants' gains by the rule of the module docstring, from the paper's ``eps`` [s] and ``a`` [1/s]."""
    return {"surface_damping": 0.7, "integral_pole": 3.0 * a, "eso_pole": 1.0 / eps, "disturbance_pole": 3.0 * a}


def surface_gains(p: ControllerParameters) -> tuple[float, float, float]:
    """``(c2, c1, c0)`` of the stiffness-matched surface: integral (1) or ESO (2) variant."""
    w0 = oil_column_stiffness(p.nominal)
    zeta = p.surface_damping
    if p.disturbance_rejection == 1:
        lam = p.integral_pole
        omega = math.sqrt(zeta * zeta * lam * lam + w0) - zeta * lam
        return (lam + 2.0 * zeta * omega, w0, lam * omega * omega)
    return (2.0 * zeta * math.sqrt(w0), w0, 0.0)


def model_jerk(model, reference, a: float) -> float:
    """Third derivative of the reference model: it follows the reference with a triple pole at ``-a``."""
    f0, f1, f2 = model
    r0, r1, r2, r3 = reference
    return r3 + 3.0 * a * (r2 - f2) + 3.0 * a * a * (r1 - f1) + a * a * a * (r0 - f0)


def reference_model_rhs(t: float, model, reference, a: float) -> tuple[float, float, float]:
    """Right-hand side of the reference model ``t`` after the reference's sample (Taylor-predicted)."""
    return (model[1], model[2], model_jerk(model, predict_reference(reference, t), a))


def robust_law(z, model, reference, y: float, sigma: float, disturbance: float, surface,
               p: ControllerParameters) -> tuple[float, float]:
    """System input ``u`` and surface ``s`` of the variants' law on the chain estimate ``z``.

    ``model`` is the reference model (its value and two derivatives), ``y`` the measured force
    (the integral's error), ``sigma`` the integral of the surface, ``disturbance`` the estimate
    of the lumped disturbance, ``surface`` the gains of :func:`surface_gains`.
    """
    nominal = p.nominal
    z1, z2, z3 = z
    ks_m = nominal.ks / nominal.m
    c_m = nominal.c / nominal.m
    c2, c1, c0 = surface
    f0, f1, f2 = model
    f3 = model_jerk(model, reference, p.a)
    e1 = f0 - z1
    e2 = f1 - z2
    e3 = f2 - z3
    s = e3 + c2 * e2 + c1 * e1 + c0 * sigma
    g1_, g2_ = coupling_gains(z1, nominal)
    bracket = (c1 * e2 + c2 * e3 + f3 + ks_m * (1.0 + g1_) * z2 + c_m * z3 + c0 * (f0 - y) - disturbance
               + switching_term(s, p))
    return bracket / (ks_m * g2_), s


def _interpolated(t: float, state, y0: float, slope: float, u: float, nominal, gains, rhs):
    """An observer's right-hand side with the measurement ``y0 + slope*t`` (first-order hold)."""
    return rhs(t, state, y0 + slope * t, u, nominal, gains)


def _chain(estimate, p: ControllerParameters) -> tuple[float, float, float]:
    """The chain coordinates (10) of the estimate (observer (8)), or the estimate (observer (34))."""
    if p.observer == 0:
        n = p.nominal
        x1, x2, x3 = estimate[0], estimate[1], estimate[2]
        return (x1, x2, (n.ks * (x3 - x1) - n.c * x2) / n.m)
    return (estimate[0], estimate[1], estimate[2])


class HOSMC:
    """High-gain observer and sliding-mode law as a sampled-data controller.

    At each sampling instant call :meth:`sample` with the measured force and the
    reference (it sets :attr:`v_in` and :attr:`s`), then :meth:`advance` over the
    following step: the observer integrates with the sample and the voltage held, as a
    digital controller with a sampler and a zero-order hold does. ``params.observer``
    chooses observer (8) with law (22) or observer (34) with law (37); the internal
    :attr:`estimate` is :math:`\\hat x` or :math:`\\hat q` accordingly, and
    :meth:`state_estimate` gives :math:`\\hat x` in both cases.

    ``params.disturbance_rejection`` 1 or 2 runs a variant of the module docstring: its
    state adds :attr:`disturbance` (:math:`\\hat d`, variant 2; :attr:`gains` are then the
    extended observer's four), :attr:`sigma` (variant 1), the reference model :attr:`model`,
    the last sampled :attr:`reference`, the last measured :attr:`error` to the model, the held
    voltage's :attr:`limited` flag and :attr:`pending` (with ``interpolate_measurement`` the
    observer is integrated over a step by the :meth:`sample` that ends it).
    """

    def __init__(self, params: ControllerParameters):
        self.params = params
        if params.observer == 0:
            self.gains = high_gain_observer_gains(params.eps, params.nominal)
            self.observer_rhs, self.law = high_gain_observer_rhs, sliding_mode_control
        else:
            self.gains = chain_observer_gains(params.eps)
            self.observer_rhs, self.law = uncertain_observer_rhs, sliding_mode_control_q
        self.surface = (0.0, 0.0, 0.0)
        if params.disturbance_rejection:
            self.surface = surface_gains(params)
        if params.disturbance_rejection == 2:
            self.gains = extended_observer_gains(params.eso_pole, params.disturbance_pole, params.nominal,
                                                 params.observer == 1)
            self.observer_rhs = extended_observer_rhs if params.observer == 0 else extended_uncertain_observer_rhs
        self.reset()

    def reset(self) -> None:
        p = self.params
        x0 = (p.xhat1_0, p.xhat2_0, p.xhat3_0)
        if p.observer == 0:
            self.estimate = x0
        else:
            n = p.nominal
            self.estimate = (x0[0], x0[1], (n.ks * (x0[2] - x0[0]) - n.c * x0[1]) / n.m)
        self.v_in = 0.0
        self.s = 0.0
        self.u_applied = 0.0
        self.last_step = 0.0
        self.measurement = x0[0]
        # the disturbance-rejecting variants (disturbance_rejection 1, 2)
        self.disturbance = 0.0
        self.sigma = 0.0
        self.model = _chain(self.estimate, p)
        self.reference = (0.0, 0.0, 0.0, 0.0)
        self.error = 0.0
        self.limited = 0
        self.pending = 0

    def state_estimate(self) -> tuple[float, float, float]:
        """:math:`(\\hat F, \\hat{\\dot F}, \\hat F_h)` of the current estimate."""
        return estimate_in_x(self.estimate, self.params)

    def sample(self, measured_force: float, reference) -> float:
        """Sample measurement and reference, evaluate the law; returns and holds the valve voltage.

        With ``sampling_compensation`` the law is evaluated at the middle of the coming
        step (assumed as long as the last one): the estimate is predicted over half a
        step by one RK4 step of the observer with the new sample and the held input,
        the reference by its Taylor expansion.
        """
        p = self.params
        if p.disturbance_rejection:
            return self._sample_robust(measured_force, reference)
        self.measurement = measured_force
        estimate = self.estimate
        if p.sampling_compensation and self.last_step > 0.0:
            half = 0.5 * self.last_step
            estimate = rk4_advance(self.observer_rhs, estimate, half, 1,
                                   (measured_force, self.u_applied, p.nominal, self.gains))
            reference = predict_reference(reference, half)
        u, self.s = self.law(estimate, reference, p)
        self.v_in = valve_voltage(u, estimate[1], p)
        # The observer must see the input the plant gets, after the limit.
        self.u_applied = self.v_in * p.nominal.gamma if estimate[1] < 0.0 else self.v_in
        return self.v_in

    def _observer_state(self):
        return (*self.estimate, self.disturbance) if self.params.disturbance_rejection == 2 else self.estimate

    def _sample_robust(self, measured_force: float, reference) -> float:
        """:meth:`sample` of the disturbance-rejecting variants (module docstring).

        Every new value is computed first and stored at the end, so a numerical failure
        leaves the controller as it was.
        """
        p = self.params
        nominal = p.nominal
        observer = self._observer_state()
        sigma = self.sigma
        model = self.model
        error = model[0] - measured_force
        step = self.last_step
        if self.pending:
            slope = (measured_force - self.measurement) / step
            n = substeps(step, p.max_step)
            observer = rk4_timed(_interpolated, observer, step, n,
                                 (self.measurement, slope, self.u_applied, nominal, self.gains, self.observer_rhs))
            increment = 0.5 * step * (self.error + error)
            if p.disturbance_rejection == 1 and not self.limited * increment > 0.0:
                sigma = sigma + increment
        at_observer, at_model, at_sigma, at_reference = observer, model, sigma, reference
        if p.sampling_compensation and step > 0.0:
            half = 0.5 * step
            at_observer = rk4_advance(self.observer_rhs, observer, half, 1,
                                      (measured_force, self.u_applied, nominal, self.gains))
            at_model = predict_reference((*model, model_jerk(model, reference, p.a)), half)[:3]
            if p.disturbance_rejection == 1:
                at_sigma = sigma + half * error
            at_reference = predict_reference(reference, half)
        z = _chain(at_observer, p)
        disturbance = at_observer[3] if p.disturbance_rejection == 2 else 0.0
        u, s = robust_law(z, at_model, at_reference, measured_force, at_sigma, disturbance, self.surface, p)
        v_in = valve_voltage(u, z[1], p)
        wanted = u / nominal.gamma if z[1] < 0.0 else u
        limited = 1 if v_in < wanted else (-1 if v_in > wanted else 0)
        # everything computed: store
        self.estimate = tuple(observer[:3])
        if p.disturbance_rejection == 2:
            self.disturbance = observer[3]
        self.sigma = sigma
        self.error = error
        self.measurement = measured_force
        self.reference = tuple(reference)
        self.pending = 0
        self.s = s
        self.v_in = v_in
        self.limited = limited
        # The observer must see the input the plant gets, after the limit.
        self.u_applied = v_in * nominal.gamma if z[1] < 0.0 else v_in
        return v_in

    def _advance_robust(self, step: float) -> None:
        """:meth:`advance` of the disturbance-rejecting variants: the reference model, and the observer and
        the integral unless the measurement is interpolated (then :meth:`sample` integrates them)."""
        p = self.params
        n = substeps(step, p.max_step)
        model = rk4_timed(reference_model_rhs, self.model, step, n, (self.reference, p.a))
        if p.interpolate_measurement:
            self.model = model
            self.pending = 1
        else:
            observer = rk4_advance(self.observer_rhs, self._observer_state(), step, n,
                                   (self.measurement, self.u_applied, p.nominal, self.gains))
            increment = step * self.error
            if p.disturbance_rejection == 1 and not self.limited * increment > 0.0:
                self.sigma = self.sigma + increment
            self.model = model
            self.estimate = tuple(observer[:3])
            if p.disturbance_rejection == 2:
                self.disturbance = observer[3]
        self.last_step = step

    # Continuous-time form (ehsfmu.studies.continuous): the law evaluated at every instant.
    def continuous_state(self):
        p = self.params
        if p.disturbance_rejection == 1:
            return (*self.estimate, self.sigma, *self.model)
        if p.disturbance_rejection == 2:
            return (*self.estimate, self.disturbance, *self.model)
        return tuple(self.estimate)

    def _split(self, state):
        """(observer state, sigma, reference model) of a continuous state of a variant."""
        if self.params.disturbance_rejection == 1:
            return tuple(state[:3]), state[3], tuple(state[4:7])
        return tuple(state[:4]), 0.0, tuple(state[4:7])

    def continuous_output(self, state, y: float, reference):
        """``(Vin, (u_c, s, ...))``: the voltage and what the observer needs, on ``state`` = estimate."""
        p = self.params
        if p.disturbance_rejection:
            observer, sigma, model = self._split(state)
            z = _chain(observer, p)
            disturbance = observer[3] if p.disturbance_rejection == 2 else 0.0
            u, s = robust_law(z, model, reference, y, sigma, disturbance, self.surface, p)
            v_in = valve_voltage(u, z[1], p)
            wanted = u / p.nominal.gamma if z[1] < 0.0 else u
            limited = 1 if v_in < wanted else (-1 if v_in > wanted else 0)
            return v_in, (v_in * p.nominal.gamma if z[1] < 0.0 else v_in, s, limited, model[0] - y)
        u, s = self.law(state, reference, p)
        v_in = valve_voltage(u, state[1], p)
        return v_in, (v_in * p.nominal.gamma if state[1] < 0.0 else v_in, s)

    def continuous_rhs(self, state, y: float, reference, aux):
        p = self.params
        if p.disturbance_rejection:
            observer, sigma, model = self._split(state)
            d_observer = self.observer_rhs(0.0, observer, y, aux[0], p.nominal, self.gains)
            d_model = (model[1], model[2], model_jerk(model, reference, p.a))
            if p.disturbance_rejection == 1:
                error = aux[3]
                return (*d_observer, 0.0 if aux[2] * error > 0.0 else error, *d_model)
            return (*d_observer, *d_model)
        return self.observer_rhs(0.0, state, y, aux[0], self.params.nominal, self.gains)

    def continuous_estimate(self, state):
        return estimate_in_x(tuple(state[:3]), self.params)

    @staticmethod
    def continuous_surface(aux) -> float:
        return aux[1]

    def advance(self, step: float) -> None:
        """Integrate the observer over ``step`` with the held input and measurement sample."""
        if self.params.disturbance_rejection:
            return self._advance_robust(step)
        n = substeps(step, self.params.max_step)
        self.estimate = rk4_advance(self.observer_rhs, self.estimate, step, n,
                                    (self.measurement, self.u_applied, self.params.nominal, self.gains))
        self.last_step = step
