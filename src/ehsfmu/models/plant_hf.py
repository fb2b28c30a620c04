r"""A higher-fidelity single-rod actuator: servo-valve dynamics, orifice flows, leakage, friction, end stops.

The paper's plant (:mod:`ehsfmu.models.plant`, eq. (1)-(4)) has a linear valve flow
:math:`Q = KV_{in}`, no supply pressure, no valve dynamics, no friction and no
leakage. This model keeps its piston, chambers and spring load and adds what a real
actuator has. State :math:`(L, \dot L, P_1, P_2, x_v, \dot x_v)` with absolute pressures.

**Servo valve** (second order, normalised spool position :math:`x_v \in [-1, 1]`):

.. math::

    \ddot x_v = \omega_v^2\,(\mathrm{sat}(V_{in}/V_r) - x_v) - 2\zeta_v\omega_v\dot x_v,

with the input range :math:`V_r` (±10 V), and :math:`x_v` held in [-1, 1] (the spool's stroke).
With ``valve_dynamics`` off, :math:`x_v = \mathrm{sat}(V_{in}/V_r)` at once (infinite bandwidth).

**Orifice flows** of a critically centred four-way valve through its four metering edges
(supply to A, A to tank, supply to B, B to tank), :math:`Q_1` into chamber 1 and :math:`Q_2`
out of chamber 2:

.. math::

    x_v \ge 0:\ Q_1 = k_{PA}x_v\,\varphi(P_s - P_1),\ Q_2 = k_{BT}x_v\,\varphi(P_2 - P_t);\qquad
    x_v < 0:\ Q_1 = k_{AT}x_v\,\varphi(P_1 - P_t),\ Q_2 = k_{PB}x_v\,\varphi(P_s - P_2),

    \varphi(\Delta p) = \frac{\Delta p}{\sqrt{|\Delta p| + p_{lam}}},

the turbulent :math:`\mathrm{sign}(\Delta p)\sqrt{|\Delta p|}` made laminar (linear, smooth)
for :math:`|\Delta p| \lesssim p_{lam}`. **Operating point and flow gains**: at rest with no
load, :math:`P_1A_1 = P_2A_2` and :math:`P_1 + P_2 = P_s + P_t` (the pressures at which steady
motion keeps :math:`Q_1/Q_2 = A_1/A_2` in both directions). Each edge's coefficient makes its
flow gain there the one of the paper's eq. (3): :math:`\partial Q_1/\partial V_{in} = K` and
:math:`\partial Q_2/\partial V_{in} = K/\gamma` extending, :math:`\gamma K` and :math:`K`
retracting, so the nominal controller's model is exact at that point. Away from it the
flows follow the pressure drops (for example, the retracting gains fall as the head-side
pressure falls towards the tank's). With ``linear_flow`` the flows are eq. (3) itself,
:math:`Q_1 = KV_rx_v` (:math:`\gamma KV_rx_v` retracting), :math:`Q_2 = Q_1/\gamma`
(:math:`KV_rx_v` retracting).

**Chambers**, :math:`V_1 = V_{01} + A_1L`, :math:`V_2 = V_{02} - A_2L`, with internal leakage
:math:`Q_l = C_l(P_1 - P_2)` and a relief flow :math:`Q_{r,i} = C_r\max(P_i - P_s, 0)`:

.. math::

    \dot P_1 = \frac{\beta(P_1)}{V_1}(Q_1 - A_1\dot L - Q_l - Q_{r,1}) + \frac{d_2}{2A_1},\qquad
    \dot P_2 = \frac{\beta(P_2)}{V_2}(A_2\dot L - Q_2 + Q_l - Q_{r,2}) - \frac{d_2}{2A_2},

    \beta(P) = \beta_e\big(1 - e^{-P/p_{c}}\big)\quad (P > 0),

the bulk modulus falling to zero as the absolute pressure approaches zero (released air,
cavitation), so that no pressure becomes negative, and the relief keeping them below
:math:`P_s`.

**Piston**, with viscous and smoothed Coulomb friction and end stops at
:math:`L_{min}, L_{max}` (stiffness :math:`k_e`, damping :math:`c_e` beyond them):

.. math::

    m\ddot L = P_1A_1 - P_2A_2 - c\dot L - F_c\tanh(\dot L/v_s) - k_sL - F_e + \frac{m}{k_s}d_1.

The measured force is the spring's, :math:`F = k_sL`, as in the paper. In the limit of
``linear_flow``, no valve dynamics, an input range that never saturates, no leakage,
no Coulomb friction, and end stops never reached, the model is the paper's pressure
model (1)-(3) shifted by the rest pressures.
"""
from __future__ import annotations

import math

from .integrators import rk4_advance, substeps
from .parameters import PlantHFParameters
from .plant import ChamberVolumeError

__all__ = ["orifice", "rest_pressures", "edge_coefficients", "hf_rhs", "PlantHF"]


def orifice(delta_p: float, laminar: float) -> float:
    """:math:`\\varphi(\\Delta p)`: turbulent orifice law, laminar near zero pressure drop."""
    return delta_p / math.sqrt(abs(delta_p) + laminar)


def rest_pressures(p: PlantHFParameters) -> tuple[float, float]:
    """Chamber pressures at rest with no load: :math:`P_1A_1 = P_2A_2`, :math:`P_1 + P_2 = P_s + P_t`."""
    a = p.actuator
    total = p.Ps + p.Pt
    return total * a.A2 / (a.A1 + a.A2), total * a.A1 / (a.A1 + a.A2)


def edge_coefficients(p: PlantHFParameters) -> tuple[float, float, float, float]:
    """:math:`(k_{PA}, k_{AT}, k_{PB}, k_{BT})` [m³/(s·√Pa)]: eq. (3)'s flow gains at the rest pressures."""
    head, rod = rest_pressures(p)
    a, lam = p.actuator, p.laminar_pressure
    full = a.K * p.valve_input_range
    return (full / orifice(p.Ps - head, lam), a.gamma * full / orifice(head - p.Pt, lam),
            full / orifice(p.Ps - rod, lam), full / (a.gamma * orifice(rod - p.Pt, lam)))


def _valve_command(v_in: float, p: PlantHFParameters) -> float:
    command = v_in / p.valve_input_range
    return 1.0 if command > 1.0 else (-1.0 if command < -1.0 else command)


def _bulk_modulus(pressure: float, p: PlantHFParameters) -> float:
    if pressure <= 0.0:
        return 0.0
    return p.actuator.beta_e * -math.expm1(-pressure / p.cavitation_pressure)


def hf_rhs(t: float, state, v_in: float, p: PlantHFParameters, edges: tuple,
           d1: float = 0.0, d2: float = 0.0) -> tuple:
    """Right-hand side on :math:`(L, \\dot L, P_1, P_2, x_v, \\dot x_v)` for valve voltage ``v_in``."""
    a = p.actuator
    L, v, P1, P2, xv, wv = state
    V1 = a.V01 + a.A1 * L
    V2 = a.V02 - a.A2 * L
    if not (V1 > 0.0 and V2 > 0.0):
        raise ChamberVolumeError(f"chamber volume vanished at L = {L!r} m (V1 = {V1:.3g} m3, V2 = {V2:.3g} m3): "
                                 f"the end stops at {p.L_min:g} and {p.L_max:g} m did not hold the piston")
    if p.valve_dynamics:
        command = _valve_command(v_in, p)
        omega = p.valve_bandwidth
        dxv, dwv = wv, omega * omega * (command - xv) - 2.0 * p.valve_damping * omega * wv
        if (xv >= 1.0 and dxv > 0.0) or (xv <= -1.0 and dxv < 0.0):
            dxv, dwv = 0.0, 0.0
    else:
        xv, dxv, dwv = _valve_command(v_in, p), 0.0, 0.0
    if p.linear_flow:
        flow = a.K * p.valve_input_range * xv
        Q1, Q2 = (a.gamma * flow, flow) if v < 0.0 else (flow, flow / a.gamma)
    elif xv >= 0.0:
        Q1 = edges[0] * xv * orifice(p.Ps - P1, p.laminar_pressure)
        Q2 = edges[3] * xv * orifice(P2 - p.Pt, p.laminar_pressure)
    else:
        Q1 = edges[1] * xv * orifice(P1 - p.Pt, p.laminar_pressure)
        Q2 = edges[2] * xv * orifice(p.Ps - P2, p.laminar_pressure)
    leak = p.leakage * (P1 - P2)
    relief1 = p.relief_coefficient * (P1 - p.Ps) if P1 > p.Ps else 0.0
    relief2 = p.relief_coefficient * (P2 - p.Ps) if P2 > p.Ps else 0.0
    if L > p.L_max:
        stop = p.stop_stiffness * (L - p.L_max) + p.stop_damping * v
    elif L < p.L_min:
        stop = p.stop_stiffness * (L - p.L_min) + p.stop_damping * v
    else:
        stop = 0.0
    friction = a.c * v + (p.coulomb_friction * math.tanh(v / p.stribeck_velocity) if p.coulomb_friction else 0.0)
    accel = (P1 * a.A1 - P2 * a.A2 - friction - a.ks * L - stop) / a.m + d1 / a.ks
    return (v, accel,
            _bulk_modulus(P1, p) / V1 * (Q1 - a.A1 * v - leak - relief1) + d2 / (2.0 * a.A1),
            _bulk_modulus(P2, p) / V2 * (a.A2 * v - Q2 + leak - relief2) - d2 / (2.0 * a.A2),
            dxv, dwv)


class PlantHF:
    """The higher-fidelity actuator as a stepping model: RK4 with sub-steps of at most ``max_step``."""

    def __init__(self, params: PlantHFParameters):
        self.params = params
        self.edges = edge_coefficients(params)
        self.reset()

    def reset(self) -> None:
        p = self.params
        P1, P2 = rest_pressures(p) if p.start_at_rest else (p.P1_0, p.P2_0)
        self.state = (p.L0, p.v0, P1, P2, 0.0, 0.0)

    def advance(self, step: float, v_in: float, d1: float = 0.0, d2: float = 0.0) -> None:
        """Integrate over ``step`` seconds with the inputs held (zero-order hold)."""
        n = substeps(step, self.params.max_step)
        state = rk4_advance(hf_rhs, self.state, step, n, (v_in, self.params, self.edges, d1, d2))
        if not self.params.valve_dynamics:
            state = (*state[:4], _valve_command(v_in, self.params), 0.0)
        else:
            xv = min(max(state[4], -1.0), 1.0)
            state = (*state[:4], xv, state[5] if xv == state[4] else 0.0)
        self.state = state

    def outputs(self) -> dict[str, float]:
        """The outputs of :class:`ehsfmu.models.plant.Plant` (pressures absolute here) and the spool position."""
        L, v, P1, P2, xv, _ = self.state
        a = self.params.actuator
        return {"F": a.ks * L, "dF": a.ks * v, "Fh": P1 * a.A1 - P2 * a.A2,
                "L": L, "v": v, "P1": P1, "P2": P2, "xv": xv}
