r"""Continuous-time closed loop: plant (4)/(31) and any controller of the project, solved with scipy.

For HOSMC the six states :math:`(x, \hat x)` obey

.. math::

    \dot x = f(x, u_p(t)) + d(t),\qquad
    \dot{\hat x} = f(\hat x, u_c(t)) + \theta\,(x_1 - \hat x_1),

(with observer (34) and law (37) on :math:`\hat q` when ``controller.observer`` is 1),
where :math:`V_{in}(t)` is law (22) evaluated on :math:`\hat x(t)` and the reference at
:math:`t` with no sampling, :math:`u_p = \gamma V_{in}` when :math:`x_2 < 0` (the plant's
flows, eq. (3)) and :math:`u_c = \gamma V_{in}` when :math:`\hat x_2 < 0` (the
controller's belief). The baselines enter the same way through their continuous-time
forms (``continuous_output``/``continuous_rhs`` of :class:`ehsfmu.models.backstepping.PIOBC`,
:class:`ehsfmu.models.pi_control.PIForceController`). This is the limit a co-simulation
approaches as its communication step goes to zero, and the truth the co-simulation is
tested against.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .controllers import kind_of_parameters
from ..models.parameters import ControllerParameters, PlantParameters, ReferenceParameters
from ..models.plant import reduced_from_pressure, reduced_rhs
from ..models.reference import reference_signal

__all__ = ["ClosedLoopSolution", "simulate_closed_loop", "closed_loop_rhs", "NO_CONTINUOUS_FORM"]


@dataclass(frozen=True)
class ClosedLoopSolution:
    """Time series of the continuous closed loop (arrays of shape (n,) or (n, 3))."""

    time: np.ndarray
    x: np.ndarray
    xhat: np.ndarray
    reference: np.ndarray
    v_in: np.ndarray
    s: np.ndarray
    """Estimated sliding surface (HOSMC; NaN for the other controllers)."""

    @property
    def error(self) -> np.ndarray:
        """Tracking error :math:`y_d - F` [N]."""
        return self.reference[:, 0] - self.x[:, 0]

    @property
    def estimation_error(self) -> np.ndarray:
        """Observer error :math:`F - \\hat F` [N]."""
        return self.x[:, 0] - self.xhat[:, 0]


#: Why the continuous loop refuses ``design = 1`` (the compiled loop, closed_loop.c, gives the same text).
NO_CONTINUOUS_FORM = ("design = 1: the sampled-data design (ehsfmu.models.sampled_control) is made for the "
                      "communication step it is called with and has no continuous-time form; the continuous "
                      "closed loop solves design = 0")


def _refuse_sampled_design(controller) -> None:
    """Raise ``ValueError`` for the sampled-data design: its period, gains and reference model come from the step.

    Its parameter set is a :class:`ControllerParameters` like the paper's law, whose continuous form would
    otherwise be solved in its place.
    """
    if isinstance(controller, ControllerParameters) and controller.design == 1:
        raise ValueError(NO_CONTINUOUS_FORM)


def closed_loop_rhs(plant: PlantParameters, controller, reference: ReferenceParameters,
                    disturbance: Callable[[float], tuple[float, float]] | None = None, model=None):
    """The loop's right-hand side ``rhs(t, state)`` and its initial state, state = (x, controller's state).

    ``model`` is the controller's model (built from ``controller`` when not given).

    Raises
    ------
    ValueError
        For ``controller.design = 1``, which has no continuous-time form.
    """
    _refuse_sampled_design(controller)
    actuator = plant.actuator
    model = model if model is not None else kind_of_parameters(controller).model(controller)
    output, controller_rhs = model.continuous_output, model.continuous_rhs

    def clip(v):
        if plant.saturate_valve:
            return min(max(v, -plant.Vmax), plant.Vmax)
        return v

    def rhs(t, state):
        x, internal = state[:3], state[3:]
        ref = reference_signal(t, reference)
        v_in, aux = output(internal, x[0], ref)
        d1, d2 = disturbance(t) if disturbance else (0.0, 0.0)
        dx = reduced_rhs(t, x, clip(v_in), actuator, d1, d2)
        return (*dx, *controller_rhs(internal, x[0], ref, aux))

    x0 = reduced_from_pressure((plant.L0, plant.v0, plant.P1_0, plant.P2_0), actuator)
    return rhs, (*x0, *model.continuous_state())


def simulate_closed_loop(plant: PlantParameters | None = None,
                         controller=None,
                         reference: ReferenceParameters | None = None,
                         stop_time: float = 10.0, output_step: float = 1e-3,
                         disturbance: Callable[[float], tuple[float, float]] | None = None,
                         rtol: float = 1e-8, atol: float = 1e-8,
                         method: str = "DOP853", max_step: float | None = None) -> ClosedLoopSolution:
    """Solve the closed loop on [0, stop_time] and sample it every ``output_step``.

    Parameters
    ----------
    controller : ControllerParameters, PIOBCParameters or PIParameters, optional
        The controller, chosen by the type of its parameters (default: HOSMC).
    disturbance : callable, optional
        ``d(t) -> (d1, d2)`` of eq. (31) [N/s², N/s]; none by default.

    Raises
    ------
    ValueError
        For ``controller.design = 1``: the sampled-data design has no continuous-time form.
    """
    plant = plant or PlantParameters()
    controller = controller or ControllerParameters()
    reference = reference or ReferenceParameters()
    _refuse_sampled_design(controller)
    model = kind_of_parameters(controller).model(controller)
    output = model.continuous_output
    n_controller = len(model.continuous_state())
    rhs, initial = closed_loop_rhs(plant, controller, reference, disturbance, model)
    n = int(round(stop_time / output_step))
    time = np.arange(n + 1) * output_step
    from scipy.integrate import solve_ivp  # here: 0.6 s of import that the compiled solves never need

    sol = solve_ivp(rhs, (0.0, time[-1]), initial, method=method, t_eval=time,
                    rtol=rtol, atol=atol, max_step=output_step if max_step is None else max_step)
    if not sol.success:
        raise RuntimeError(f"closed-loop solve failed at t = {sol.t[-1]:.6g} s: {sol.message}")
    states = sol.y.T
    references = np.array([reference_signal(t, reference) for t in time])
    outputs = [output(states[i, 3:], states[i, 0], references[i]) for i in range(len(time))]
    surface = getattr(model, "continuous_surface", lambda aux: float("nan"))
    xhat = np.array([model.continuous_estimate(row) for row in states[:, 3:3 + n_controller]])
    return ClosedLoopSolution(time=time, x=states[:, :3], xhat=xhat, reference=references,
                              v_in=np.array([o[0] for o in outputs]),
                              s=np.array([surface(aux) for _, aux in outputs]))
