r"""Parameter sets of the models, with units, ranges and the paper's defaults.

Every model of the package takes one frozen dataclass defined here; the FMUs read
their start values, units, descriptions and allowed ranges from the same fields, so
this module is the single source of defaults.

Values are those of Sec. V-A of the paper (taken from its reference [26]):

.. math::

    \beta_e = 1.5\cdot10^9\ \mathrm{Pa},\quad K = 3.7\cdot10^{-6}\ \mathrm{m^3/(s\,V)},\quad
    A_1 = 2.463\cdot10^{-3}\ \mathrm{m^2},\quad A_2 = 1.455\cdot10^{-3}\ \mathrm{m^2},

    V_{01} = 3.079\cdot10^{-4}\ \mathrm{m^3},\quad V_{02} = 1.820\cdot10^{-4}\ \mathrm{m^3},\quad
    m = 6\ \mathrm{kg},\quad c = 500\ \mathrm{N\,s/m},\quad k_s = 1.206\cdot10^5\ \mathrm{N/m},

and the flow factor :math:`\gamma = A_1/A_2` (eq. (3)). The controller defaults are
:math:`\varepsilon = 0.01`, :math:`a = 10`, :math:`\Gamma = 1000`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Any

__all__ = [
    "ActuatorParameters",
    "PlantParameters",
    "ControllerParameters",
    "ReferenceParameters",
    "DisturbanceParameters",
    "PIOBCParameters",
    "PIParameters",
    "PlantHFParameters",
    "LoadCellParameters",
    "SWITCHING_LAWS",
    "OBSERVERS",
    "DISTURBANCE_REJECTION",
    "DESIGNS",
    "REFERENCE_DERIVATIVES",
    "REFERENCE_MODES",
    "validate",
    "check_value",
    "describe_range",
]

#: Switching terms of the sliding-mode law, by the integer code the FMU uses.
SWITCHING_LAWS = {0: "linear", 1: "sign", 2: "saturation"}
#: Observers of the controller, by the integer code the FMU uses.
OBSERVERS = {0: "nominal", 1: "uncertain"}
#: Disturbance-rejecting variants of the law (ehsfmu.models.control), by the integer code the FMU uses.
DISTURBANCE_REJECTION = {0: "none", 1: "integral surface", 2: "extended-state observer"}
#: Controller designs (ehsfmu.models.control, ehsfmu.models.sampled_control), by the integer code the FMU uses.
DESIGNS = {0: "continuous-time law", 1: "sampled-data"}
#: Where the sampled-data design takes the reference's derivatives from, by the integer code the FMU uses.
REFERENCE_DERIVATIVES = {0: "auto", 1: "inputs", 2: "estimated"}
#: Reference signal shapes, by the integer code the FMU uses.
REFERENCE_MODES = {0: "sine", 1: "step"}


def _field(default: Any, unit: str, description: str, *, low: float | None = None,
           low_open: bool = True, high: float | None = None, finite: bool = True,
           choices: dict | None = None):
    """A dataclass field whose metadata carries unit, description and allowed range."""
    return field(default=default, metadata=dict(
        unit=unit, description=description, low=low, low_open=low_open,
        high=high, finite=finite, choices=choices))


def describe_range(meta: dict) -> str:
    """The allowed range of a field, in words, for error messages and documentation."""
    if meta.get("choices"):
        return "one of " + ", ".join(f"{k} ({v})" for k, v in meta["choices"].items())
    low, high = meta.get("low"), meta.get("high")
    parts = []
    def number(value):  # an Integer's bound in full (2147483647, not 2.14748e+09)
        return str(value) if isinstance(value, int) else f"{value:g}"

    if low is not None:
        parts.append(f"{'>' if meta.get('low_open', True) else '>='} {number(low)}")
    if high is not None:
        parts.append(f"<= {number(high)}")
    text = " and ".join(parts) if parts else "any value"
    integer = isinstance(low, int) and (high is None or isinstance(high, int))
    return f"{text}, finite" if meta.get("finite", True) and not integer else text


def check_value(name: str, value: Any, meta: dict) -> None:
    """Check one value against a field's declared range (its metadata); a ``ValueError`` naming it otherwise."""
    if meta.get("choices") is not None:
        if value not in meta["choices"]:
            raise ValueError(f"{name} = {value!r} is invalid: allowed {describe_range(meta)}")
        return
    if isinstance(value, bool):
        return
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number") from None
    bad = math.isnan(number) or (meta.get("finite", True) and math.isinf(number))
    low, high = meta.get("low"), meta.get("high")
    if low is not None:
        bad = bad or (number <= low if meta.get("low_open", True) else number < low)
    if high is not None:
        bad = bad or number > high
    if bad:
        raise ValueError(f"{name} = {value!r} is invalid: allowed range {describe_range(meta)}")


def validate(params: Any, prefix: str = "") -> None:
    """Check every field of a parameter dataclass against its declared range.

    Raises
    ------
    ValueError
        Naming the first offending field, its value and the allowed range.
    """
    for f in fields(params):
        value = getattr(params, f.name)
        if hasattr(value, "__dataclass_fields__"):
            validate(value, prefix=f"{prefix}{f.name}.")
            continue
        check_value(prefix + f.name, value, f.metadata)


@dataclass(frozen=True)
class ActuatorParameters:
    """Physical parameters of the single-rod actuator and its spring load, eq. (1)-(4)."""

    beta_e: float = _field(1.5e9, "Pa", "effective bulk modulus of the oil", low=0.0)
    K: float = _field(3.7e-6, "m3/(s.V)", "flow gain of the servo valve", low=0.0)
    A1: float = _field(2.463e-3, "m2", "head-side piston area", low=0.0)
    A2: float = _field(1.455e-3, "m2", "rod-side piston area", low=0.0)
    V01: float = _field(3.079e-4, "m3", "head-side chamber volume at L = 0", low=0.0)
    V02: float = _field(1.820e-4, "m3", "rod-side chamber volume at L = 0", low=0.0)
    m: float = _field(6.0, "kg", "mass of the moving parts", low=0.0)
    c: float = _field(500.0, "N.s/m", "viscous damping coefficient", low=0.0, low_open=False)
    ks: float = _field(1.206e5, "N/m", "stiffness of the spring load", low=0.0)

    def __post_init__(self):
        validate(self)

    @cached_property
    def gamma(self) -> float:
        """Flow factor :math:`\\gamma = A_1/A_2` of eq. (3) [-]."""
        return self.A1 / self.A2

    @cached_property
    def force_limits(self) -> tuple[float, float]:
        """Open interval of spring force [N] inside which both chamber volumes are positive."""
        return (-self.ks * self.V01 / self.A1, self.ks * self.V02 / self.A2)


@dataclass(frozen=True)
class PlantParameters:
    """The plant: the actuator, its initial state, valve limit and integration step."""

    actuator: ActuatorParameters = field(default_factory=ActuatorParameters)
    L0: float = _field(0.0, "m", "initial rod displacement")
    v0: float = _field(0.0, "m/s", "initial rod velocity")
    P1_0: float = _field(0.0, "Pa", "initial head-side pressure (relative)")
    P2_0: float = _field(0.0, "Pa", "initial rod-side pressure (relative)")
    saturate_valve: bool = _field(False, "", "clip the valve voltage to +-Vmax")
    Vmax: float = _field(10.0, "V", "valve input range, used when saturate_valve is set", low=0.0)
    max_step: float = _field(1e-4, "s", "largest internal RK4 step (sub-steps a longer communication step)", low=0.0)

    def __post_init__(self):
        validate(self)
        low, high = self.actuator.force_limits
        force = self.actuator.ks * self.L0
        if not low < force < high:
            raise ValueError(f"L0 = {self.L0!r} is invalid: allowed range "
                             f"{low / self.actuator.ks:g} < L0 < {high / self.actuator.ks:g} m "
                             "(both chamber volumes positive)")


@dataclass(frozen=True)
class PlantHFParameters:
    """The higher-fidelity actuator of :mod:`ehsfmu.models.plant_hf`: valve, supply, leakage, friction, end stops.

    Valve defaults: a bandwidth of 100 Hz and a damping of 0.7, the order of the -90 degree
    frequency and damping that data sheets of two-stage industrial servo valves give at
    full supply pressure. Supply 210 bar, tank 1 bar (absolute pressures). Leakage: 0.1 l/min
    at 100 bar across the piston. Coulomb friction 100 N (about 1 % of the force at 210 bar
    on the rod side), smoothed over 1 mm/s. End stops 10 cm either side of L = 0.
    """

    actuator: ActuatorParameters = field(default_factory=ActuatorParameters)
    Ps: float = _field(21e6, "Pa", "supply pressure (absolute)", low=0.0)
    Pt: float = _field(1e5, "Pa", "tank pressure (absolute)", low=0.0, low_open=False)
    valve_input_range: float = _field(10.0, "V", "valve voltage for full spool opening (input range)", low=0.0)
    valve_dynamics: bool = _field(True, "", "second-order spool dynamics (off: infinite bandwidth)")
    valve_bandwidth: float = _field(2.0 * math.pi * 100.0, "rad/s", "natural frequency of the spool", low=0.0)
    valve_damping: float = _field(0.7, "1", "damping ratio of the spool", low=0.0)
    linear_flow: bool = _field(False, "", "the paper's linear flow Q = K Vin instead of the orifice law")
    laminar_pressure: float = _field(1e5, "Pa", "pressure drop below which the orifice flow turns laminar",
                                     low=0.0)
    leakage: float = _field(1.7e-13, "m3/(s.Pa)", "internal leakage coefficient across the piston",
                            low=0.0, low_open=False)
    coulomb_friction: float = _field(100.0, "N", "Coulomb friction force", low=0.0, low_open=False)
    stribeck_velocity: float = _field(1e-3, "m/s", "velocity over which the Coulomb friction is smoothed",
                                      low=0.0)
    cavitation_pressure: float = _field(1e5, "Pa", "pressure scale over which the bulk modulus vanishes "
                                        "towards zero absolute pressure", low=0.0)
    relief_coefficient: float = _field(1e-10, "m3/(s.Pa)", "flow coefficient of the relief above Ps",
                                       low=0.0, low_open=False)
    L_min: float = _field(-0.1, "m", "end stop, retracted")
    L_max: float = _field(0.1, "m", "end stop, extended")
    stop_stiffness: float = _field(1e8, "N/m", "stiffness of the end stops", low=0.0)
    stop_damping: float = _field(5e4, "N.s/m", "damping of the end stops", low=0.0, low_open=False)
    L0: float = _field(0.0, "m", "initial rod displacement")
    v0: float = _field(0.0, "m/s", "initial rod velocity")
    start_at_rest: bool = _field(True, "", "start at the rest pressures (P1 A1 = P2 A2, P1 + P2 = Ps + Pt) "
                                 "instead of P1_0, P2_0")
    P1_0: float = _field(1e7, "Pa", "initial head-side pressure (absolute), when start_at_rest is off",
                         low=0.0, low_open=False)
    P2_0: float = _field(1e7, "Pa", "initial rod-side pressure (absolute), when start_at_rest is off",
                         low=0.0, low_open=False)
    max_step: float = _field(1e-4, "s", "largest internal RK4 step (sub-steps a longer communication step)",
                             low=0.0)

    def __post_init__(self):
        validate(self)
        a = self.actuator
        # the rest pressures (ehsfmu.models.plant_hf.rest_pressures) strictly between Pt and Ps: the valve's
        # edge coefficients divide by the orifice flows of those drops, reversed or zero otherwise
        total = self.Ps + self.Pt
        head, rod = total * a.A2 / (a.A1 + a.A2), total * a.A1 / (a.A1 + a.A2)
        if not (self.Pt < head < self.Ps and self.Pt < rod < self.Ps):
            ratio = max(a.gamma, 1.0 / a.gamma)
            raise ValueError(f"Ps = {self.Ps!r}, Pt = {self.Pt!r} are invalid: allowed Ps > {ratio:.6g} * Pt "
                             f"(gamma = A1/A2 = {a.gamma:.6g}: both rest pressures between Pt and Ps)")
        low, high = -a.V01 / a.A1, a.V02 / a.A2
        if not low < self.L_min < self.L_max < high:
            raise ValueError(f"L_min = {self.L_min!r}, L_max = {self.L_max!r} are invalid: allowed "
                             f"{low:.6g} < L_min < L_max < {high:.6g} m (both chambers keep a volume)")
        if not self.L_min <= self.L0 <= self.L_max:
            raise ValueError(f"L0 = {self.L0!r} is invalid: allowed range L_min <= L0 <= L_max "
                             f"({self.L_min:g} .. {self.L_max:g} m)")


@dataclass(frozen=True)
class ControllerParameters:
    """High-gain observer (8) and sliding-mode law (22), with their nominal plant model.

    ``disturbance_rejection`` selects the paper's law (0) or one of its disturbance-rejecting
    variants (1, 2) of :mod:`ehsfmu.models.control`; the fields after ``max_step`` are theirs.
    """

    nominal: ActuatorParameters = field(default_factory=ActuatorParameters)
    observer: int = _field(0, "", "observer and law: nominal eq. (8)+(22), or uncertain eq. (34)+(37)",
                           choices=OBSERVERS)
    eps: float = _field(0.01, "s", "observer bandwidth parameter epsilon, eq. (8)", low=0.0)
    a: float = _field(10.0, "1/s", "sliding-surface parameter a, eq. (13)", low=0.0)
    Gamma: float = _field(1000.0, "1/s", "gain of the linear switching term Gamma*s, eq. (16)",
                          low=0.0, low_open=False)
    switching: int = _field(0, "", "switching term", choices=SWITCHING_LAWS)
    switching_gain: float = _field(5e6, "N/s3", "gain of the sign and saturation switching terms",
                                   low=0.0, low_open=False)
    boundary_layer: float = _field(100.0, "N/s2", "boundary-layer width of the saturation term", low=0.0)
    saturate_output: bool = _field(False, "", "clip the output voltage to +-Vmax, the valve's input range: "
                                   "disturbance_rejection 1 and 2 need it on a valve that saturates "
                                   "(the realistic actuator's packages set it)")
    Vmax: float = _field(10.0, "V", "output voltage limit, used when saturate_output is set", low=0.0)
    sampling_compensation: bool = _field(False, "", "evaluate the law at the observer's half-step "
                                         "prediction (compensates the zero-order hold)")
    xhat1_0: float = _field(0.0, "N", "initial estimate of F")
    xhat2_0: float = _field(0.0, "N/s", "initial estimate of dF/dt")
    xhat3_0: float = _field(0.0, "N", "initial estimate of P1*A1 - P2*A2")
    max_step: float = _field(1e-4, "s", "largest internal RK4 step of the observer", low=0.0)
    # Disturbance rejection (ehsfmu.models.control): appended so that the value references above stay.
    disturbance_rejection: int = _field(0, "", "variant of the law: the paper's (22)/(37), an integral "
                                        "stiffness-matched sliding surface, or an extended-state observer "
                                        "cancelling the lumped disturbance; 1 and 2 need saturate_output where the "
                                        "valve saturates (set by the realistic actuator's packages)",
                                        choices=DISTURBANCE_REJECTION)
    surface_damping: float = _field(0.7, "1", "damping ratio of the oil-column pair of the sliding dynamics "
                                    "(disturbance_rejection 1 and 2)", low=0.0)
    integral_pole: float = _field(30.0, "1/s", "real pole of the integral sliding surface, rule 3*a "
                                  "(disturbance_rejection 1)", low=0.0)
    eso_pole: float = _field(100.0, "1/s", "real pole of the extended-state observer, rule 1/eps "
                             "(disturbance_rejection 2)", low=0.0)
    disturbance_pole: float = _field(30.0, "1/s", "pole of the disturbance estimate, rule 3*a "
                                     "(disturbance_rejection 2)", low=0.0)
    interpolate_measurement: bool = _field(True, "", "integrate the observer with the measurement interpolated "
                                           "between the two samples of each step (disturbance_rejection 1 "
                                           "and 2)")
    # The sampled-data design (ehsfmu.models.sampled_control): appended so that the value references above stay.
    design: int = _field(0, "", "controller design: the continuous-time law evaluated at the samples (the paper's "
                         "and its variants, for steps that resolve the oil column), or the sampled-data design "
                         "made for the step it is called with", choices=DESIGNS)
    sampled_bandwidth: float = _field(0.2, "1", "feedback bandwidth times the feedback delay, kappa = lambda*Td "
                                      "(design 1)", low=0.0, high=1.0)
    reaching_ratio: float = _field(2.0, "1", "reaching-law gain over the surface's pole, Gamma/lambda (design 1)",
                                   low=0.0, high=100.0)
    implicit_switching_gain: float = _field(0.0, "N/s", "gain rho of the sign term of the implicit reaching law "
                                            "(design 1; 0: linear reaching law)", low=0.0, low_open=False)
    reference_derivatives: int = _field(0, "", "where design 1 takes dF_ref .. d3F_ref from: auto (estimated "
                                        "from the F_ref samples until an input is non-zero), the inputs, or "
                                        "estimated", choices=REFERENCE_DERIVATIVES)
    valve_bandwidth: float = _field(0.0, "rad/s", "natural frequency of the servo valve in design 1's model "
                                    "(0: an ideal valve)", low=0.0, low_open=False)
    valve_damping: float = _field(0.7, "1", "damping ratio of the servo valve in design 1's model", low=0.0)
    # The sensor design 1 is told (ehsfmu.models.sampled_control): appended so that the value references above stay.
    sensor_noise: float = _field(0.0, "N", "standard deviation of the force reading's noise, quantization "
                                 "included (design 1; 0: a perfect sensor)", low=0.0, low_open=False, high=1e4)
    measurement_delay: int = _field(0, "", "whole communication steps by which the force reading lags the "
                                    "force (design 1)", low=0, low_open=False, high=16)
    disturbance_drift: float = _field(300.0, "N/s3", "second derivative of the force-rate error that design 1's force "
                                      "estimator follows (with a told sensor: sets the estimator's bandwidth against "
                                      "sensor_noise; about 0.2 max|d3F_ref/dt3| for a 20 % model error: 320 on fig3)",
                                      low=0.0, high=1e9)

    def __post_init__(self):
        validate(self)
        # The observer is integrated by RK4 in sub-steps of at most max_step. Its error poles lie between
        # about 1/eps and 2.7/eps (1.15/eps for eps <= 1 ms), and RK4 is stable only for |pole * step| below
        # about 2.8: eps >= max_step keeps them resolved (at h = max_step = 0.1 ms fig3 still runs at
        # eps = 80 us and fails at 50 us, with F = nan below that); the same for the extended-state
        # observer's pole.
        if not self.eps >= self.max_step:
            raise ValueError(f"eps = {self.eps!r} is invalid: allowed range eps >= max_step = {self.max_step:.6g} s "
                             "(the observer's RK4 sub-step must resolve its poles; lower max_step for a smaller eps)")
        if self.disturbance_rejection == 2 and not self.eso_pole * self.max_step <= 1.0:
            raise ValueError(f"eso_pole = {self.eso_pole!r} is invalid: allowed range eso_pole <= 1/max_step = "
                             f"{1.0 / self.max_step:.6g} 1/s (the observer's RK4 sub-step must resolve its poles; "
                             "lower max_step for a faster pole)")


@dataclass(frozen=True)
class PIOBCParameters:
    """Reconstructed PI observer and backstepping law of the paper's reference [26].

    Gains are those printed in Sec. V-A; they act on scaled states and scaled time
    (see :mod:`ehsfmu.models.backstepping`), whose units are the two time-unit fields.
    """

    nominal: ActuatorParameters = field(default_factory=ActuatorParameters)
    L1_1: float = _field(0.181, "1", "proportional observer gain on the force (scaled units)")
    L1_2: float = _field(0.016, "1", "proportional observer gain on the force rate (scaled units)")
    L1_3: float = _field(0.104, "1", "proportional observer gain on the load pressure (scaled units)")
    L2_1: float = _field(0.0, "1", "integral observer gain on the force (scaled units)")
    L2_2: float = _field(0.0, "1", "integral observer gain on the force rate (scaled units)")
    L2_3: float = _field(1e4, "1", "integral observer gain on the load pressure (scaled units)")
    k1: float = _field(1.5, "1", "backstepping gain of the force error (scaled time)", low=0.0)
    k2: float = _field(1.0, "1", "backstepping gain of the force-rate error (scaled time)", low=0.0)
    k3: float = _field(1.0, "1", "backstepping gain of the force-acceleration error (scaled time)", low=0.0)
    observer_time_unit: float = _field(1e-3, "s", "time unit of the observer's scaled equations", low=0.0)
    control_time_unit: float = _field(0.06, "s", "time unit of the backstepping law's scaled equations",
                                      low=0.0)
    saturate_output: bool = _field(False, "", "clip the output voltage to +-Vmax")
    Vmax: float = _field(10.0, "V", "output voltage limit, used when saturate_output is set", low=0.0)
    xhat1_0: float = _field(0.0, "N", "initial estimate of F")
    xhat2_0: float = _field(0.0, "N/s", "initial estimate of dF/dt")
    xhat3_0: float = _field(0.0, "N", "initial estimate of P1*A1 - P2*A2")
    max_step: float = _field(1e-4, "s", "largest internal RK4 step of the observer", low=0.0)

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class PIParameters:
    """Industrial PI force loop on the measured force, with output limit and anti-windup.

    The default gains follow the tuning rule of :func:`ehsfmu.models.pi_control.pi_tuning`
    for the paper's actuator (to three digits).
    """

    Kp: float = _field(0.136, "V/N", "proportional gain", low=0.0, low_open=False)
    Ki: float = _field(0.671, "V/(N.s)", "integral gain", low=0.0, low_open=False)
    saturate_output: bool = _field(True, "", "clip the output voltage to +-Vmax (anti-windup by "
                                   "conditional integration)")
    Vmax: float = _field(10.0, "V", "output voltage limit, used when saturate_output is set", low=0.0)
    # Appended so that the value references above stay.
    filter_cutoff: float = _field(0.0, "Hz", "cutoff of the first-order low-pass on F_meas (0: no filter)",
                                  low=0.0, low_open=False, high=1e5)

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class ReferenceParameters:
    """Desired force: offset + amplitude*sin(omega*t), or a prefiltered step."""

    mode: int = _field(0, "", "signal shape", choices=REFERENCE_MODES)
    offset: float = _field(1200.0, "N", "constant part (sine) or initial value (step)")
    amplitude: float = _field(200.0, "N", "sine amplitude, or step height")
    omega: float = _field(2.0, "rad/s", "sine angular frequency", low=0.0, low_open=False)
    step_time: float = _field(0.0, "s", "time of the step", low=0.0, low_open=False)
    prefilter_bandwidth: float = _field(50.0, "rad/s", "bandwidth of the third-order step prefilter", low=0.0)

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class DisturbanceParameters:
    """Disturbances of eq. (31): d1 = A1 cos(omega t) (mismatched), d2 = A2 cos(omega t) (matched)."""

    d1_amplitude: float = _field(10.0, "N/s2", "amplitude of the mismatched disturbance d1")
    d2_amplitude: float = _field(100.0, "N/s", "amplitude of the matched disturbance d2")
    omega: float = _field(1.0, "rad/s", "angular frequency of both disturbances", low=0.0, low_open=False)

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class LoadCellParameters:
    """The force sensor between the plant and the controller (:mod:`ehsfmu.models.sensor`).

    A load cell and its amplifier (noise, bias), an optional first-order anti-alias filter,
    an ADC (range and quantization step) and a delay of whole communication steps. All
    defaults give a perfect sensor: the reading is the force.
    """

    noise_std: float = _field(0.0, "N", "standard deviation of the Gaussian noise, white at the samples",
                              low=0.0, low_open=False, high=1e6)
    seed: int = _field(0, "", "seed of the noise (sample k is a function of seed and k alone)",
                       low=0, low_open=False, high=2 ** 31 - 1)
    resolution: float = _field(0.0, "N", "quantization step of the ADC (0: none)", low=0.0, low_open=False,
                               high=1e6)
    full_scale: float = _field(0.0, "N", "range of the ADC, the reading clipped to +-full_scale (0: none)",
                               low=0.0, low_open=False)
    delay_samples: int = _field(0, "", "whole communication steps by which the reading lags the force",
                                low=0, low_open=False, high=16)
    bias: float = _field(0.0, "N", "constant offset of the reading")
    filter_cutoff: float = _field(0.0, "Hz", "cutoff of the first-order anti-alias filter (0: none)",
                                  low=0.0, low_open=False, high=1e6)

    def __post_init__(self):
        validate(self)
