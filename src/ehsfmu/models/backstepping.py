r"""PI-observer-based backstepping force control (PIOBC): a reconstruction of the paper's baseline.

The paper compares HOSMC with the PIOBC of its reference [26] (Nakkarat and
Kuntanapreeda, 2009), giving only the gains: PIO :math:`L_1 = [0.181\ 0.016\ 0.104]^T`,
:math:`L_2 = [0\ 0\ 10^4]^T`, backstepping :math:`k_1 = 1.5`, :math:`k_2 = k_3 = 1`. The
equations of [26] are not public. **This module is a reconstruction, not the original
design**: a PI observer (see :mod:`ehsfmu.models.observers`) and a standard backstepping law on
the chain coordinates (10) of the paper, :math:`z = (F, \dot F, \ddot F)`, for which eq. (11)
reads

.. math::

    \dot z_1 = z_2,\quad \dot z_2 = z_3,\quad
    \dot z_3 = \varphi(z) + b(z_1)\,u,\qquad
    \varphi = -\frac{k_s}{m}\big(1 + g_1(z_1)\big)z_2 - \frac{c}{m}z_3,\quad
    b = \frac{k_s}{m}g_2(z_1).

**Backstepping in scaled time** :math:`\tau = t/T_c` with :math:`\zeta_i = T_c^{\,i-1}z_i`
(each derivative per time unit), errors :math:`\epsilon_1 = \zeta_1 - y_d`, virtual controls
:math:`\alpha_1 = y_d' - k_1\epsilon_1`, :math:`\alpha_2 = \alpha_1' - \epsilon_1 - k_2\epsilon_2`
and the input making :math:`\epsilon_3' = -\epsilon_2 - k_3\epsilon_3`. Back in seconds, with
:math:`\kappa_i = k_i/T_c` and :math:`\lambda = 1/T_c^2`:

.. math::

    e_1 = z_1 - y_d,\qquad \alpha_1 = \dot y_d - \kappa_1e_1,\qquad e_2 = z_2 - \alpha_1,

    \alpha_2 = \dot\alpha_1 - \lambda e_1 - \kappa_2e_2,\qquad e_3 = z_3 - \alpha_2,

    u = \frac{1}{b(z_1)}\big[\dot\alpha_2 - \lambda e_2 - \kappa_3e_3 - \varphi(z)\big],

where :math:`\dot\alpha_1 = \ddot y_d - \kappa_1(z_2 - \dot y_d)` and
:math:`\dot\alpha_2 = y_d^{(3)} - \kappa_1(z_3 - \ddot y_d) - \lambda(z_2 - \dot y_d)
- \kappa_2(z_3 - \dot\alpha_1)` use only the state and the reference's derivatives. On the
true state the errors obey

.. math::

    \dot{\tilde e} = \frac{1}{T_c}\begin{bmatrix}-k_1 & 1 & 0\\ -1 & -k_2 & 1\\ 0 & -1 & -k_3\end{bmatrix}
    \tilde e,\qquad \tilde e = (e_1,\ T_ce_2,\ T_c^2e_3),

with :math:`V = \tfrac12\|\tilde e\|^2`, :math:`\dot V = -(k_1\tilde e_1^2 + k_2\tilde e_2^2
+ k_3\tilde e_3^2)/T_c`: poles :math:`\{-1.258,\ -1.121 \pm 1.387j\}/T_c`. The law runs on the
PIO's estimate; the valve voltage follows from :math:`u` by the sign of :math:`\hat x_2`, as for
HOSMC.

**Choice of** :math:`T_c`. Read in SI units (:math:`T_c` = 1 s) the poles are near
−1.2 rad/s: the continuous loop converges in about 4 s, but the law then leans entirely on
cancelling :math:`\varphi`, whose oil-column term is :math:`7.8\cdot10^6 z_2`, and under the
co-simulation's zero-order hold that cancellation fails (at h = 1e-4 s the force creeps to
166 N in 6 s against 1200 N). The default :math:`T_c` = 0.06 s gives the loop the same peak
valve voltage as HOSMC on the paper's Fig. 3 scenario (25 V): the comparison is then at
equal control effort. ``control_time_unit`` changes it.
"""
from __future__ import annotations


from .integrators import rk4_advance, substeps
from .observers import pio_gains, pio_rhs
from .parameters import PIOBCParameters
from .plant import coupling_gains

__all__ = ["backstepping_control", "error_matrix", "PIOBC"]


def error_matrix(p: PIOBCParameters):
    """The scaled error dynamics :math:`\\dot{\\tilde e} = M\\tilde e/T_c` (rows of M)."""
    return ((-p.k1, 1.0, 0.0), (-1.0, -p.k2, 1.0), (0.0, -1.0, -p.k3))


def backstepping_control(xhat, reference, p: PIOBCParameters) -> float:
    """System input :math:`u` of the backstepping law for the estimate ``xhat`` = (F, dF/dt, Fh).

    Parameters
    ----------
    xhat : sequence of 3 float
        :math:`(\\hat F, \\hat{\\dot F}, \\hat F_h)` [N, N/s, N].
    reference : sequence of 4 float
        :math:`(y_d, \\dot y_d, \\ddot y_d, y_d^{(3)})` [N, N/s, N/s², N/s³].
    """
    n = p.nominal
    x1, x2, x3 = xhat[0], xhat[1], xhat[2]
    r, dr, d2r, d3r = reference
    unit = p.control_time_unit
    kappa1, kappa2, kappa3 = p.k1 / unit, p.k2 / unit, p.k3 / unit
    cross = 1.0 / (unit * unit)
    ks_m, c_m = n.ks / n.m, n.c / n.m
    z1, z2 = x1, x2
    z3 = ks_m * (x3 - x1) - c_m * x2
    e1 = z1 - r
    e2 = z2 - (dr - kappa1 * e1)
    dalpha1 = d2r - kappa1 * (z2 - dr)
    e3 = z3 - (dalpha1 - cross * e1 - kappa2 * e2)
    dalpha2 = d3r - kappa1 * (z3 - d2r) - cross * (z2 - dr) - kappa2 * (z3 - dalpha1)
    g1_, g2_ = coupling_gains(z1, n)
    phi = -ks_m * (1.0 + g1_) * z2 - c_m * z3
    return (dalpha2 - cross * e2 - kappa3 * e3 - phi) / (ks_m * g2_)


class PIOBC:
    """PI observer and backstepping law as a sampled-data controller (same protocol as HOSMC).

    :meth:`sample` takes the measured force and the reference, evaluates the law on the
    current estimate and holds the voltage; :meth:`advance` integrates the observer
    over the step with the held input and measurement sample.
    """

    def __init__(self, params: PIOBCParameters):
        self.params = params
        self.gains = pio_gains((params.L1_1, params.L1_2, params.L1_3),
                               (params.L2_1, params.L2_2, params.L2_3),
                               params.observer_time_unit, params.nominal)
        self.reset()

    def reset(self) -> None:
        p = self.params
        self.estimate = (p.xhat1_0, p.xhat2_0, p.xhat3_0, 0.0)
        self.v_in = 0.0
        self.u_applied = 0.0
        self.measurement = p.xhat1_0

    def state_estimate(self) -> tuple[float, float, float]:
        return self.estimate[:3]

    @property
    def integral(self) -> float:
        """:math:`\\sigma = \\int (y - \\hat x_1)\\,dt` [N·s]."""
        return self.estimate[3]

    def _voltage(self, estimate, reference) -> tuple[float, float]:
        p = self.params
        u = backstepping_control(estimate, reference, p)
        gamma = p.nominal.gamma
        retracting = estimate[1] < 0.0
        v_in = u / gamma if retracting else u
        if p.saturate_output:
            v_in = min(max(v_in, -p.Vmax), p.Vmax)
        return v_in, (v_in * gamma if retracting else v_in)

    def sample(self, measured_force: float, reference) -> float:
        self.measurement = measured_force
        self.v_in, self.u_applied = self._voltage(self.estimate, reference)
        return self.v_in

    # Continuous-time form (ehsfmu.studies.continuous).
    def continuous_state(self):
        return tuple(self.estimate)

    def continuous_output(self, state, y: float, reference):
        v_in, u_applied = self._voltage(state, reference)
        return v_in, (u_applied,)

    def continuous_rhs(self, state, y: float, reference, aux):
        return pio_rhs(0.0, state, y, aux[0], self.params.nominal, self.gains)

    def continuous_estimate(self, state):
        return tuple(state[:3])

    def advance(self, step: float) -> None:
        n = substeps(step, self.params.max_step)
        self.estimate = rk4_advance(pio_rhs, self.estimate, step, n,
                                    (self.measurement, self.u_applied, self.params.nominal, self.gains))
