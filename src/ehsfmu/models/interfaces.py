"""The FMU interfaces of the models: inputs, outputs and parameter set of every FMU.

One table per FMU, shared by both editions: the pythonfmu adapters of ``fmus/`` register
their variables from it, and the native edition generates its variable tables and
model descriptions from it, so both editions have the same names, units, descriptions
and value references. Every signal is ``(name, unit, description)``; the parameters are
the fields of the interface's parameter dataclass (:mod:`ehsfmu.models.parameters`).

The variables of an FMU come in this order, which fixes their value references:
inputs, outputs, then the parameters in dataclass field order (nested sets flattened).

Every output is computed at the end of initialization (from the parameters and the
inputs set in initialization mode) and at the end of every step; none is a direct
function of the inputs between steps (a co-simulation step samples the inputs). Which
inputs each output's value after initialization depends on follows from how each model
initializes, and is declared with the table (``initial_dependencies``):

- the plants (eqs. (1)-(4); the HF variant) start from a state given by their parameters
  and compute their outputs from it: no output depends on an input at initialization;
- HOSMC (observer (8), law (22)) evaluates the law on the observer's initial estimate,
  a parameter, and on the reference: ``Vin`` depends on ``F_ref`` .. ``d3F_ref``, the
  surface ``s`` of eq. (13) on ``F_ref`` .. ``d2F_ref``; ``F_meas`` enters only the
  observer's integration in each step. The sampled-data design (``design = 1``) starts its
  reference model at the measured force: its ``Vin`` also depends on ``F_meas`` (declared,
  one declaration for both designs), its ``s`` on nothing (zero until the first feedback);
- the PIOBC law likewise: ``Vin`` on ``F_ref`` .. ``d3F_ref``;
- the PI samples ``e = F_ref - F_meas`` and ``Vin = Kp e + integral``: both on ``F_meas``
  and ``F_ref``; the integrator starts at 0;
- the load cell (:mod:`ehsfmu.models.sensor`) samples its input: ``F_meas`` depends on ``F``
  (its first reading is that of the force set in initialization mode), the diagnostic
  ``noise`` on nothing;
- the reference and the disturbance source have no inputs.

A perturbation test checks each declaration on the FMUs (perturb each input in
initialization mode, watch each output). ``default_experiment`` is the stop time and
communication step of the scenarios the FMUs are made for (the packages' 10 s at 1e-4 s).
"""
from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass
from typing import NamedTuple

from .parameters import describe_range
from .parameters import (ControllerParameters, DisturbanceParameters, LoadCellParameters, PIOBCParameters,
                         PIParameters, PlantHFParameters, PlantParameters, ReferenceParameters)

__all__ = ["Interface", "Variable", "parameter_variables", "failure_message", "CONTROLLER_INPUTS", "CONTROLLER_OUTPUT", "PLANT_INPUTS", "INTERFACES"]

#: The inputs every force controller of the project has (the swappable interface).
CONTROLLER_INPUTS = (("F_meas", "N", "measured force"), ("F_ref", "N", "desired force"),
                     ("dF_ref", "N/s", "first derivative of the desired force"),
                     ("d2F_ref", "N/s2", "second derivative of the desired force"),
                     ("d3F_ref", "N/s3", "third derivative of the desired force"))
#: The output every force controller has; diagnostics follow it.
CONTROLLER_OUTPUT = ("Vin", "V", "valve voltage")
#: The inputs every plant of the project has (the swappable interface).
PLANT_INPUTS = (("Vin", "V", "valve voltage"),
                ("d1", "N/s2", "mismatched disturbance on d2F/dt2, eq. (31)"),
                ("d2", "N/s", "matched disturbance on dFh/dt, eq. (31)"))

_PLANT_OUTPUTS = (("F", "N", "measured load force"), ("dF", "N/s", "force rate"),
                  ("Fh", "N", "hydraulic force P1*A1 - P2*A2"), ("L", "m", "rod displacement"),
                  ("v", "m/s", "rod velocity"))
#: The reference inputs of a controller, in interface order.
_REFERENCE = ("F_ref", "dF_ref", "d2F_ref", "d3F_ref")
_ESTIMATES = (("xhat1", "N", "estimate of F"), ("xhat2", "N/s", "estimate of dF/dt"),
              ("xhat3", "N", "estimate of P1*A1 - P2*A2"))


def failure_message(error: Exception) -> str:
    """What an FMU logs for a model's exception: a ``ValueError`` is a user's bad value and its
    message says everything; other errors are named by their type (``ChamberVolumeError: ...``).

    Both editions log this text (the native models write it themselves).
    """
    return str(error) if type(error) is ValueError else f"{type(error).__name__}: {error}"


class Variable(NamedTuple):
    """One FMU variable as both editions declare it (value reference = position in the FMU's list)."""

    name: str
    causality: str          # "input", "output" or "parameter"
    type: str               # "Real", "Integer" or "Boolean"
    unit: str
    description: str
    start: float | int | bool
    path: tuple = ()        # field names from the top parameter set down to this field
    meta: dict | None = None  # the dataclass field's metadata (range), for parameters

    @property
    def variability(self) -> str:
        return "fixed" if self.causality == "parameter" else "continuous"


def parameter_variables(defaults, path: tuple = ()) -> list[Variable]:
    """The fields of a parameter set as FMU parameters, nested sets flattened in field order.

    The description ends with the allowed range in words (``(allowed > 0, finite)``).
    """
    rows = []
    for f in fields(defaults):
        value = getattr(defaults, f.name)
        if is_dataclass(value):
            rows += parameter_variables(value, path + (f.name,))
            continue
        meta = dict(f.metadata)
        kind = "Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int) else "Real"
        allowed = "true or false" if kind == "Boolean" else describe_range(meta)
        rows.append(Variable(f.name, "parameter", kind, meta["unit"] if kind == "Real" else "",
                             f"{meta['description']} (allowed {allowed})", value, path + (f.name,), meta))
    return rows


@dataclass(frozen=True)
class Interface:
    """The variables of one FMU: its model identifier, inputs, outputs and parameter set."""

    name: str
    description: str
    parameters: type
    inputs: tuple = ()
    outputs: tuple = ()
    #: ``(output, (input, ...))`` for each output whose value after initialization depends on inputs.
    initial_dependencies: tuple = ()
    #: ``(stop time, communication step)`` of the scenario the FMU is made for, in s.
    default_experiment: tuple = (10.0, 1e-4)

    def __post_init__(self):
        inputs, outputs = {n for n, _, _ in self.inputs}, {n for n, _, _ in self.outputs}
        for output, depends_on in self.initial_dependencies:
            if output not in outputs or not set(depends_on) <= inputs:
                raise ValueError(f"{self.name}: initial dependency {output} <- {depends_on} names a variable "
                                 "that is not an output / an input of the FMU")

    def initial_inputs(self, output: str) -> tuple:
        """The inputs whose values in initialization mode ``output``'s value after initialization depends on."""
        return dict(self.initial_dependencies).get(output, ())

    @property
    def signals(self) -> tuple:
        """Inputs then outputs, as ``(name, causality, unit, description)``."""
        return (tuple((n, "input", u, d) for n, u, d in self.inputs)
                + tuple((n, "output", u, d) for n, u, d in self.outputs))

    def variables(self) -> list[Variable]:
        """Every variable of the FMU in value-reference order: signals, then parameters."""
        return ([Variable(n, c, "Real", u, d, 0.0) for n, c, u, d in self.signals]
                + parameter_variables(self.parameters()))


INTERFACES = {interface.name: interface for interface in (
    Interface("EHSPlant", "Single-rod electrohydraulic actuator with a spring load, eq. (1)-(4), (31)",
              PlantParameters, PLANT_INPUTS,
              _PLANT_OUTPUTS + (("P1", "Pa", "head-side pressure"), ("P2", "Pa", "rod-side pressure"))),
    Interface("EHSPlantHF", "Single-rod electrohydraulic actuator with servo-valve dynamics, orifice flows, "
              "supply pressure, leakage, friction and end stops", PlantHFParameters, PLANT_INPUTS,
              _PLANT_OUTPUTS + (("P1", "Pa", "head-side pressure (absolute)"),
                                ("P2", "Pa", "rod-side pressure (absolute)"), ("xv", "1", "spool position, -1 .. 1"))),
    Interface("HOSMCController", "High-gain observer (8) and sliding-mode force law (22)", ControllerParameters,
              CONTROLLER_INPUTS, (CONTROLLER_OUTPUT, *_ESTIMATES, ("s", "N/s2", "estimated sliding surface, eq. (13)")),
              initial_dependencies=(("Vin", ("F_meas", *_REFERENCE)), ("s", _REFERENCE[:3]))),
    Interface("PIOBCController", "PI observer and backstepping force law (reconstruction of the paper's "
              "baseline [26])", PIOBCParameters, CONTROLLER_INPUTS,
              (CONTROLLER_OUTPUT, *_ESTIMATES, ("sigma", "N.s", "integral of the output error y - xhat1")),
              initial_dependencies=(("Vin", _REFERENCE),)),
    Interface("PIController", "Industrial PI force loop with output limit and anti-windup", PIParameters,
              CONTROLLER_INPUTS, (CONTROLLER_OUTPUT, ("e", "N", "sampled force error F_ref - F_meas"),
                                  ("integral", "V", "state of the integrator")),
              initial_dependencies=(("Vin", ("F_meas", "F_ref")), ("e", ("F_meas", "F_ref")))),
    Interface("ForceReference", "Desired force: sine or prefiltered step, with three analytic derivatives",
              ReferenceParameters, (), (("F_ref", "N", "desired force"), ("dF_ref", "N/s", "its first derivative"),
                                        ("d2F_ref", "N/s2", "its second derivative"),
                                        ("d3F_ref", "N/s3", "its third derivative"))),
    Interface("DisturbanceSource", "Disturbances d1 = A1 cos(omega t), d2 = A2 cos(omega t) of eq. (31)",
              DisturbanceParameters, (), (("d1", "N/s2", "mismatched disturbance on d2F/dt2, eq. (31)"),
                                          ("d2", "N/s", "matched disturbance on dFh/dt, eq. (31)"))),
    Interface("LoadCell", "Force sensor: load cell noise, anti-alias filter, bias, ADC range and quantization, "
              "delay of whole communication steps", LoadCellParameters, (("F", "N", "force on the load cell"),),
              (("F_meas", "N", "measured force, the reading"),
               ("noise", "N", "noise of the reading's sample (before filter, ADC and delay)")),
              initial_dependencies=(("F_meas", ("F",)),)),
)}
