r"""Single-rod electrohydraulic actuator with a spring load, eq. (1)-(4) and (31).

Pressure form, eq. (1)-(3), state :math:`(L, \dot L, P_1, P_2)`:

.. math::

    m\ddot L = P_1A_1 - P_2A_2 - c\dot L - k_s L + \frac{m}{k_s} d_1

    \dot P_1 = \frac{\beta_e}{V_1}(Q_1 - A_1\dot L) + \frac{d_2}{2A_1},\qquad
    \dot P_2 = \frac{\beta_e}{V_2}(A_2\dot L - Q_2) - \frac{d_2}{2A_2}

with :math:`V_1 = V_{01} + A_1 L`, :math:`V_2 = V_{02} - A_2 L`, the load force
:math:`F = k_s L` (friction neglected, as in the paper) and the direction-dependent
valve flows of eq. (3): :math:`Q_1 = \gamma K V_{in}, Q_2 = K V_{in}` when
:math:`\dot L < 0`, :math:`Q_1 = K V_{in}, Q_2 = K V_{in}/\gamma` otherwise.

Reduced form, eq. (4) with the disturbances of eq. (31), state
:math:`x = (F, \dot F, F_h)`, :math:`F_h = P_1A_1 - P_2A_2`:

.. math::

    \dot x_1 = x_2,\qquad
    \dot x_2 = -\frac{k_s}{m}x_1 - \frac{c}{m}x_2 + \frac{k_s}{m}x_3 + d_1,\qquad
    \dot x_3 = -g_1(x_1)x_2 + g_2(x_1)u + d_2

    g_1(x_1) = \frac{\beta_e A_1^2}{k_sV_{01} + A_1x_1} + \frac{\beta_e A_2^2}{k_sV_{02} - A_2x_1},\qquad
    g_2(x_1) = \frac{\beta_e A_1Kk_s}{k_sV_{01} + A_1x_1} + \frac{\beta_e A_2Kk_s}{(k_sV_{02} - A_2x_1)\gamma}

with :math:`u = \gamma V_{in}` when :math:`x_2 < 0`, :math:`u = V_{in}` otherwise.
The disturbances enter the pressure form so that both forms are the same system:
:math:`d_1` [N/s²] acts on :math:`\ddot F` and :math:`d_2` [N/s] on :math:`\dot F_h`,
split equally between the two chambers.

Both forms are singular where a chamber volume vanishes, at
:math:`F = -k_sV_{01}/A_1` and :math:`F = k_sV_{02}/A_2`; reaching either raises
:class:`ChamberVolumeError` instead of returning a non-finite derivative.
"""
from __future__ import annotations


from .integrators import rk4_advance, substeps
from .parameters import ActuatorParameters, PlantParameters

__all__ = [
    "ChamberVolumeError",
    "coupling_gains",
    "g1",
    "g2",
    "plant_input",
    "reduced_rhs",
    "pressure_rhs",
    "reduced_from_pressure",
    "Plant",
]


class ChamberVolumeError(ArithmeticError):
    """The state reached a chamber-volume singularity (piston at a cylinder end)."""


def _chamber_volume_error(x1: float, V1: float, V2: float, p: ActuatorParameters) -> ChamberVolumeError:
    low, high = p.force_limits
    return ChamberVolumeError(
        f"chamber volume vanished at force F = {x1!r} N: the model is valid only for "
        f"{low:.6g} < F < {high:.6g} N (V1 = {V1:.3g} m3, V2 = {V2:.3g} m3)")


def _chamber_denominators(x1: float, p: ActuatorParameters) -> tuple[float, float]:
    """:math:`k_sV_1` and :math:`k_sV_2` at force ``x1``, the denominators of eq. (4), both checked."""
    head = p.ks * p.V01 + p.A1 * x1
    rod = p.ks * p.V02 - p.A2 * x1
    if not (head > 0.0 and rod > 0.0):
        raise _chamber_volume_error(x1, head / p.ks, rod / p.ks, p)
    return head, rod


def coupling_gains(x1: float, p: ActuatorParameters) -> tuple[float, float]:
    """Both :math:`g_1(x_1)` and :math:`g_2(x_1)` of eq. (4), sharing the volume check."""
    head, rod = _chamber_denominators(x1, p)
    return (p.beta_e * (p.A1 ** 2 / head + p.A2 ** 2 / rod),
            p.beta_e * p.K * p.ks * (p.A1 / head + p.A2 / (rod * p.gamma)))


def g1(x1: float, p: ActuatorParameters) -> float:
    """:math:`g_1(x_1)` of eq. (4), dimensionless (it maps dF/dt [N/s] to dFh/dt [N/s])."""
    return coupling_gains(x1, p)[0]


def g2(x1: float, p: ActuatorParameters) -> float:
    """:math:`g_2(x_1)` of eq. (4) [N/(s V)]."""
    return coupling_gains(x1, p)[1]


def plant_input(v_in: float, rate: float, p: ActuatorParameters) -> float:
    """System input :math:`u` of eq. (4) seen by the plant: :math:`\\gamma V_{in}` when retracting."""
    return p.gamma * v_in if rate < 0.0 else v_in


def reduced_rhs(t: float, x, v_in: float, p: ActuatorParameters,
                d1: float = 0.0, d2: float = 0.0) -> tuple[float, float, float]:
    """Right-hand side of the reduced model (4)/(31) for valve voltage ``v_in``."""
    x1, x2, x3 = x
    g1_, g2_ = coupling_gains(x1, p)
    u = p.gamma * v_in if x2 < 0.0 else v_in
    ks_m = p.ks / p.m
    return (x2,
            -ks_m * x1 - p.c / p.m * x2 + ks_m * x3 + d1,
            -g1_ * x2 + g2_ * u + d2)


def pressure_rhs(t: float, state, v_in: float, p: ActuatorParameters,
                 d1: float = 0.0, d2: float = 0.0) -> tuple[float, float, float, float]:
    """Right-hand side of the pressure model (1)-(3) for valve voltage ``v_in``."""
    L, v, P1, P2 = state
    V1 = p.V01 + p.A1 * L
    V2 = p.V02 - p.A2 * L
    if not (V1 > 0.0 and V2 > 0.0):  # the volumes themselves: what eq. (2) divides by
        raise _chamber_volume_error(p.ks * L, V1, V2, p)
    if v < 0.0:
        Q1, Q2 = p.gamma * p.K * v_in, p.K * v_in
    else:
        Q1, Q2 = p.K * v_in, p.K * v_in / p.gamma
    accel = (P1 * p.A1 - P2 * p.A2 - p.c * v - p.ks * L) / p.m + d1 / p.ks
    return (v,
            accel,
            p.beta_e / V1 * (Q1 - p.A1 * v) + d2 / (2.0 * p.A1),
            p.beta_e / V2 * (p.A2 * v - Q2) - d2 / (2.0 * p.A2))


def reduced_from_pressure(state, p: ActuatorParameters) -> tuple[float, float, float]:
    """Map :math:`(L, \\dot L, P_1, P_2)` to :math:`(F, \\dot F, F_h)`."""
    L, v, P1, P2 = state
    return (p.ks * L, p.ks * v, P1 * p.A1 - P2 * p.A2)


class Plant:
    """The actuator as a stepping model: pressure form, RK4 with sub-steps.

    Parameters
    ----------
    params : PlantParameters
        Physics, initial state, valve limit and the largest internal step.
    """

    def __init__(self, params: PlantParameters):
        self.params = params
        self.reset()

    def reset(self) -> None:
        p = self.params
        self.state = (p.L0, p.v0, p.P1_0, p.P2_0)

    def valve_voltage(self, v_in: float) -> float:
        """The voltage the valve acts on: ``v_in``, clipped to ±Vmax when saturation is on."""
        if self.params.saturate_valve:
            limit = self.params.Vmax
            return limit if v_in > limit else (-limit if v_in < -limit else v_in)
        return v_in

    def advance(self, step: float, v_in: float, d1: float = 0.0, d2: float = 0.0) -> None:
        """Integrate over ``step`` seconds with inputs held constant (zero-order hold)."""
        n = substeps(step, self.params.max_step)
        self.state = rk4_advance(pressure_rhs, self.state, step, n,
                                 (self.valve_voltage(v_in), self.params.actuator, d1, d2))

    def outputs(self) -> dict[str, float]:
        """Measured force and the other physical outputs, SI units."""
        L, v, P1, P2 = self.state
        a = self.params.actuator
        return {"F": a.ks * L, "dF": a.ks * v, "Fh": P1 * a.A1 - P2 * a.A2,
                "L": L, "v": v, "P1": P1, "P2": P2}
