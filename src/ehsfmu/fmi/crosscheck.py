"""Reference results of every FMU in the fmi-cross-check layout, computed from the pure models.

For each FMU the build writes ``<Model>/<Model>_ref.opt`` (start, stop, step, tolerance),
``<Model>/<Model>_ref.csv`` (its outputs at every communication point) and, for FMUs
with inputs, ``<Model>/<Model>_in.csv``, so that another tool can check its import of the
FMU against ours (``fmpy.util.validate_result`` does that in the tests).

The inputs are the signals of the paper's Fig. 3 closed loop (plant, reference, no
disturbance), sampled every ``h``: for the plant, the voltage of the HOSMC loop; for
each controller, the measurement and reference of its own loop; for the sensor, the plant's
force of the HOSMC loop. The references follow the protocol of a
co-simulation importer such as fmpy's ``simulate_fmu``: the inputs at the start time are
set in initialization mode; before the step from :math:`t_k` the inputs at :math:`t_k`
are set. A controller samples its inputs at the end of each step (see
:class:`ehsfmu.fmi.adapter.SampledController`), and so does the sensor
(:class:`ehsfmu.fmi.adapter.SampledSensor`), so their outputs at :math:`t_{k+1}` come
from the inputs at :math:`t_k`. Only the pure models run here, no FMU.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..models.backstepping import PIOBC
from ..models.control import HOSMC
from ..models.disturbance import disturbance_signal
from ..models.parameters import (ControllerParameters, DisturbanceParameters, LoadCellParameters, PIOBCParameters,
                                 PIParameters, PlantHFParameters, PlantParameters, ReferenceParameters)
from ..models.pi_control import PIForceController
from ..models.plant import Plant
from ..models.plant_hf import PlantHF
from ..models.reference import reference_signal
from ..models.sensor import LoadCell

__all__ = ["cross_check_cases", "write_cross_check", "STOP_TIME", "STEP"]

STOP_TIME = 1.0
STEP = 1e-4
CONTROLLER_INPUTS = ("F_meas", "F_ref", "dF_ref", "d2F_ref", "d3F_ref")
PLANT_OUTPUTS = ("F", "dF", "Fh", "L", "v", "P1", "P2")


def _closed_loop(controller, n: int, h: float, diagnostics=lambda model: ()):
    """The Fig. 3 loop with ``controller``, as an importer that feeds the controller the inputs of t_k.

    Returns the voltage, the controller's inputs and its outputs (Vin and ``diagnostics``)
    at t_k = k h, k = 0..n. The controller's output at t_(k+1) is computed from its
    inputs at t_k (the protocol of the module docstring), and the plant integrates the
    voltage of t_k over the step: the loop a Jacobi co-simulation runs.
    """
    plant, ref_params = Plant(PlantParameters()), ReferenceParameters()
    v_in = np.empty(n + 1)
    inputs = np.empty((n + 1, 5))
    outputs = []
    for k in range(n + 1):
        inputs[k] = (plant.outputs()["F"], *reference_signal(k * h, ref_params))
        if k == 0:
            v_in[0] = controller.sample(inputs[0, 0], tuple(inputs[0, 1:]))
            outputs.append((v_in[0], *diagnostics(controller)))
        if k < n:
            plant.advance(h, v_in[k])
            controller.advance(h)
            v_in[k + 1] = controller.sample(inputs[k, 0], tuple(inputs[k, 1:]))
            outputs.append((v_in[k + 1], *diagnostics(controller)))
    return v_in, inputs, np.array(outputs)


def cross_check_cases(stop: float = STOP_TIME, h: float = STEP) -> dict:
    """``{model: (step, input names, inputs or None, output names, outputs)}`` on the grid k·step.

    PIOBC differs in step and length. Its loop diverges under the extra step of delay of
    this protocol at h = 1e-4 s (and at 5e-5 s reaches 13 kV), so it gets ``h/4``. And the
    controller on its own is unstable: driven by recorded inputs, a perturbation of its
    state at the level of rounding grows about 20-fold every 5 ms (in the loop the plant
    damps it), so an importer's replay, whose input interpolation differs from the grid
    values by rounding, departs from any reference after about 0.05 s. Its reference
    covers 0.03 s, where the departure is below 1e-10 V.
    """
    n = int(round(stop / h))
    time = np.arange(n + 1) * h
    v_in, _, _ = _closed_loop(HOSMC(ControllerParameters()), n, h)
    cases = {}

    plant = Plant(PlantParameters())
    outputs = [list(plant.outputs().values())]
    for k in range(n):
        plant.advance(h, v_in[k])
        outputs.append(list(plant.outputs().values()))
    plant_inputs = np.column_stack([v_in, np.zeros(n + 1), np.zeros(n + 1)])
    cases["EHSPlant"] = (h, ("Vin", "d1", "d2"), plant_inputs, PLANT_OUTPUTS, np.array(outputs))
    force = np.array(outputs)[:, 0]
    sensor = LoadCell(LoadCellParameters())
    readings = [(sensor.sample(force[0]), sensor.noise)]
    for k in range(n):
        sensor.advance(h)
        readings.append((sensor.sample(force[k]), sensor.noise))
    cases["LoadCell"] = (h, ("F",), force[:, None], ("F_meas", "noise"), np.array(readings))
    plant_hf = PlantHF(PlantHFParameters())
    outputs = [list(plant_hf.outputs().values())]
    for k in range(n):
        plant_hf.advance(h, v_in[k])
        outputs.append(list(plant_hf.outputs().values()))
    cases["EHSPlantHF"] = (h, ("Vin", "d1", "d2"), plant_inputs, (*PLANT_OUTPUTS, "xv"), np.array(outputs))

    controllers = (
        ("HOSMCController", lambda: HOSMC(ControllerParameters()), ("Vin", "xhat1", "xhat2", "xhat3", "s"),
         lambda m: (*m.state_estimate(), m.s), h, stop),
        ("PIOBCController", lambda: PIOBC(PIOBCParameters()), ("Vin", "xhat1", "xhat2", "xhat3", "sigma"),
         lambda m: (*m.state_estimate(), m.integral), h / 4, min(stop, 0.03)),
        ("PIController", lambda: PIForceController(PIParameters()), ("Vin", "e", "integral"),
         lambda m: (m.error, m.integral), h, stop),
    )
    for name, make, output_names, diagnostics, step, length in controllers:
        _, inputs, outputs = _closed_loop(make(), int(round(length / step)), step, diagnostics)
        cases[name] = (step, CONTROLLER_INPUTS, inputs, output_names, outputs)
    reference = ReferenceParameters()
    cases["ForceReference"] = (h, (), None, ("F_ref", "dF_ref", "d2F_ref", "d3F_ref"),
                               np.array([reference_signal(t, reference) for t in time]))
    disturbance = DisturbanceParameters()
    cases["DisturbanceSource"] = (h, (), None, ("d1", "d2"),
                                  np.array([disturbance_signal(t, disturbance) for t in time]))
    return cases


def _write_csv(path: Path, time: np.ndarray, names, values: np.ndarray) -> None:
    header = ",".join(f'"{name}"' for name in ("time", *names))
    np.savetxt(path, np.column_stack([time, values]), delimiter=",", header=header, comments="", fmt="%.17g")


def write_cross_check(out: Path, stop: float = STOP_TIME, h: float = STEP) -> list[Path]:
    """Write the three files of every FMU into ``out/<Model>/``; returns the written paths."""
    out = Path(out)
    written = []
    for model, (step, input_names, inputs, output_names, outputs) in cross_check_cases(stop, h).items():
        time = np.arange(len(outputs)) * step
        folder = out / model
        folder.mkdir(parents=True, exist_ok=True)
        options = folder / f"{model}_ref.opt"
        options.write_text(f"StartTime, 0.0\nStopTime, {float(time[-1]):.12g}\nStepSize, {step!r}\nRelTol, 1e-06\n")
        reference = folder / f"{model}_ref.csv"
        _write_csv(reference, time, output_names, outputs)
        written += [options, reference]
        if inputs is not None:
            path = folder / f"{model}_in.csv"
            _write_csv(path, time, input_names, inputs)
            written.append(path)
    return written
