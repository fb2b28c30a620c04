r"""Continuous-time closed loop: plant (4)/(31), observer (8) and law (22), solved with scipy.

The six states :math:`(x, \hat x)` obey

.. math::

    \dot x = f(x, u_p(t)) + d(t),\qquad
    \dot{\hat x} = f(\hat x, u_c(t)) + \theta\,(x_1 - \hat x_1),

(with observer (34) and law (37) on :math:`\hat q` when ``controller.observer`` is 1),
where :math:`V_{in}(t)` is law (22) evaluated on :math:`\hat x(t)` and the reference at
:math:`t` with no sampling, :math:`u_p = \gamma V_{in}` when :math:`x_2 < 0` (the plant's
flows, eq. (3)) and :math:`u_c = \gamma V_{in}` when :math:`\hat x_2 < 0` (the
controller's belief). This is the limit a co-simulation approaches as its
communication step goes to zero, and the truth the co-simulation is tested against.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from .control import HOSMC, estimate_in_x, valve_voltage
from .parameters import ControllerParameters, PlantParameters, ReferenceParameters
from .plant import reduced_from_pressure, reduced_rhs
from .reference import reference_signal

__all__ = ["ClosedLoopSolution", "simulate_closed_loop"]


@dataclass(frozen=True)
class ClosedLoopSolution:
    """Time series of the continuous closed loop (arrays of shape (n,) or (n, 3))."""

    time: np.ndarray
    x: np.ndarray
    xhat: np.ndarray
    reference: np.ndarray
    v_in: np.ndarray
    s: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """Tracking error :math:`y_d - F` [N]."""
        return self.reference[:, 0] - self.x[:, 0]

    @property
    def estimation_error(self) -> np.ndarray:
        """Observer error :math:`F - \\hat F` [N]."""
        return self.x[:, 0] - self.xhat[:, 0]


def simulate_closed_loop(plant: PlantParameters | None = None,
                         controller: ControllerParameters | None = None,
                         reference: ReferenceParameters | None = None,
                         stop_time: float = 10.0, output_step: float = 1e-3,
                         disturbance: Callable[[float], tuple[float, float]] | None = None,
                         rtol: float = 1e-8, atol: float = 1e-8,
                         method: str = "DOP853") -> ClosedLoopSolution:
    """Solve the closed loop on [0, stop_time] and sample it every ``output_step``.

    Parameters
    ----------
    disturbance : callable, optional
        ``d(t) -> (d1, d2)`` of eq. (31) [N/s², N/s]; none by default.
    """
    plant = plant or PlantParameters()
    controller = controller or ControllerParameters()
    reference = reference or ReferenceParameters()
    actuator = plant.actuator
    structure = HOSMC(controller)
    observer_rhs, law, gains = structure.observer_rhs, structure.law, structure.gains
    gamma_c = controller.nominal.gamma

    def clip(v):
        if plant.saturate_valve:
            return min(max(v, -plant.Vmax), plant.Vmax)
        return v

    def control(t, xhat):
        ref = reference_signal(t, reference)
        u, s = law(xhat, ref, controller)
        return valve_voltage(u, xhat[1], controller), s, ref

    def rhs(t, state):
        x, xhat = state[:3], state[3:]
        v_in = control(t, xhat)[0]
        d1, d2 = disturbance(t) if disturbance else (0.0, 0.0)
        dx = reduced_rhs(t, x, clip(v_in), actuator, d1, d2)
        u_c = gamma_c * v_in if xhat[1] < 0.0 else v_in
        dxhat = observer_rhs(t, xhat, x[0], u_c, controller.nominal, gains)
        return (*dx, *dxhat)

    n = int(round(stop_time / output_step))
    time = np.arange(n + 1) * output_step
    x0 = reduced_from_pressure((plant.L0, plant.v0, plant.P1_0, plant.P2_0), actuator)
    xhat0 = structure.estimate
    sol = solve_ivp(rhs, (0.0, time[-1]), (*x0, *xhat0), method=method, t_eval=time,
                    rtol=rtol, atol=atol, max_step=output_step)
    if not sol.success:
        raise RuntimeError(f"closed-loop solve failed at t = {sol.t[-1]:.6g} s: {sol.message}")
    states = sol.y.T
    outputs = [control(t, states[i, 3:]) for i, t in enumerate(time)]
    xhat = np.array([estimate_in_x(row, controller) for row in states[:, 3:]])
    return ClosedLoopSolution(time=time, x=states[:, :3], xhat=xhat,
                              reference=np.array([o[2] for o in outputs]),
                              v_in=np.array([o[0] for o in outputs]),
                              s=np.array([o[1] for o in outputs]))
