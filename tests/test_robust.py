"""The disturbance-rejecting variants of HOSMC (``disturbance_rejection`` 1 and 2, ehsfmu.models.control).

Pure models: the gains from the stated poles, the surface's dynamics, a constant disturbance
rejected exactly in continuous time, anti-windup, the continuous-time form and its limit; the
paper's law bit-identical to before. FMUs of both editions (through fmpy): the new parameters,
their ranges, the value references kept. The issue's targets at reduced size on the native
packages (``ehsfmu.studies.robustness``; the full study is ``python -m ehsfmu.studies.robustness``).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from doc_numbers import is_printed_as

from ehsfmu.models.control import HOSMC, _interpolated, model_jerk, robust_law, surface_gains, tuning_rule
from ehsfmu.models.integrators import rk4_timed
from ehsfmu.models.interfaces import INTERFACES
from ehsfmu.models.observers import (extended_observer_gains, extended_observer_rhs, extended_uncertain_observer_rhs,
                                     oil_column_stiffness)
from ehsfmu.models.parameters import (ActuatorParameters, ControllerParameters, PlantParameters,
                                      ReferenceParameters)
from ehsfmu.models.plant import Plant, coupling_gains, reduced_rhs
from ehsfmu.models.reference import reference_signal

P = ActuatorParameters()
VARIANTS = [1, 2]


# ---- parameters and tuning rule ------------------------------------------------------------

def test_defaults_are_the_tuning_rule_at_the_papers_eps_and_a():
    c = ControllerParameters()
    assert c.disturbance_rejection == 0 and c.interpolate_measurement
    rule = tuning_rule(c.eps, c.a)
    assert {name: getattr(c, name) for name in rule} == rule == {
        "surface_damping": 0.7, "integral_pole": 30.0, "eso_pole": 100.0, "disturbance_pole": 30.0}


@pytest.mark.parametrize("field,value", [("disturbance_rejection", 3), ("disturbance_rejection", -1),
                                         ("integral_pole", 0.0), ("eso_pole", -1.0), ("disturbance_pole", math.nan),
                                         ("surface_damping", 0.0), ("surface_damping", math.inf)])
def test_invalid_variant_parameters_are_rejected_by_name(field, value):
    with pytest.raises(ValueError, match=rf"^{field} = .* is invalid: allowed"):
        ControllerParameters(**{field: value})


def test_new_fields_come_after_max_step_so_the_value_references_stay():
    names = [v.name for v in INTERFACES["HOSMCController"].variables()]
    later = names[names.index("max_step") + 1:]
    assert later[:13] == ["disturbance_rejection", "surface_damping", "integral_pole", "eso_pole",
                          "disturbance_pole", "interpolate_measurement", "design", "sampled_bandwidth",
                          "reaching_ratio", "implicit_switching_gain", "reference_derivatives", "valve_bandwidth",
                          "valve_damping"]  # the fields added since follow them


# ---- the paper's law is unchanged ------------------------------------------------------------

#: (Vin, estimate, s, plant state) after 3000 steps at h = 1e-4 of the closed loop (paper plant, Fig. 3
#: reference), computed with the code before the variants were added.
PAPER_FINGERPRINTS = {
    "default": (14.181961945217205, (1047.8652021046719, 2563.44170892933, 1057.8085298080332), -4852.278407376674,
                (0.008689853755083887, 0.02125627621802362, 263175.7279083216, -281608.8004487448)),
    "observer=1": (14.191625079724268, (1047.9797666533548, 2565.190792099652, -13784.483061796369),
                   -4873.4890370700305,
                   (0.008690804376487535, 0.021270758644374475, 263205.15697864414, -281642.50317275885)),
    "sampling_compensation": (11.919216270003062, (1069.3125490500204, 2154.499979330818, 1077.6179419874143),
                              -319.92726904583105,
                              (0.008867520568445387, 0.017865297929592617, 267966.4805582945, -287099.439427514)),
    "saturation": (10.0, (399.4176055093119, 1806.9827541755035, 406.9092268805322), 61362.71139378526,
                   (0.003312673373308709, 0.014983643808002513, 102891.83145045665, -105551.21962016678)),
}
PAPER_OPTIONS = {"default": {}, "observer=1": dict(observer=1),
                 "sampling_compensation": dict(sampling_compensation=True),
                 "saturation": dict(switching=2, saturate_output=True)}


def closed_loop(params: ControllerParameters, steps: int, h: float = 1e-4, actuator=None, reference=None):
    """The sampled closed loop as the co-simulation runs it (plant, then controller), in Python."""
    plant, controller = Plant(PlantParameters(actuator=actuator or P)), HOSMC(params)
    reference = reference or ReferenceParameters()
    v_in = controller.sample(plant.outputs()["F"], reference_signal(0.0, reference))
    forces, voltages = [plant.outputs()["F"]], [v_in]
    for k in range(steps):
        plant.advance(h, v_in)
        controller.advance(h)
        v_in = controller.sample(plant.outputs()["F"], reference_signal((k + 1) * h, reference))
        forces.append(plant.outputs()["F"])
        voltages.append(v_in)
    return plant, controller, np.array(forces), np.array(voltages)


@pytest.mark.parametrize("name", PAPER_OPTIONS)
def test_the_papers_law_is_bit_identical_to_before_the_variants(name):
    plant, controller, _, voltages = closed_loop(ControllerParameters(**PAPER_OPTIONS[name]), 3000)
    assert (voltages[-1], controller.estimate, controller.s, plant.state) == PAPER_FINGERPRINTS[name]


# ---- gains from the stated poles ---------------------------------------------------------------

ACTUATORS = [P, ActuatorParameters(beta_e=1.2e9, K=4e-6, A1=2.8e-3, m=7.0, c=300.0, ks=1.0e5)]


@pytest.mark.parametrize("actuator", ACTUATORS, ids=["paper", "other"])
@pytest.mark.parametrize("zeta,lam", [(0.7, 30.0), (0.3, 100.0), (1.5, 5.0)])
def test_integral_surface_places_its_poles_with_the_oil_columns_stiffness(actuator, zeta, lam):
    c2, c1, c0 = surface_gains(ControllerParameters(nominal=actuator, disturbance_rejection=1,
                                                    surface_damping=zeta, integral_pole=lam))
    w0 = oil_column_stiffness(actuator)
    assert c1 == w0 == actuator.ks / actuator.m * (1.0 + coupling_gains(0.0, actuator)[0])
    omega = math.sqrt(zeta ** 2 * lam ** 2 + w0) - zeta * lam
    expected = np.sort_complex(np.roots(np.polymul([1.0, lam], [1.0, 2.0 * zeta * omega, omega ** 2])))
    assert np.sort_complex(np.roots([1.0, c2, c1, c0])) == pytest.approx(expected, rel=1e-9)
    assert omega ** 2 + 2.0 * zeta * omega * lam == pytest.approx(w0, rel=1e-12)


@pytest.mark.parametrize("zeta", [0.7, 0.2])
def test_eso_surface_is_the_oil_column_pair_damped_to_zeta(zeta):
    c2, c1, c0 = surface_gains(ControllerParameters(disturbance_rejection=2, surface_damping=zeta))
    w0 = oil_column_stiffness(P)
    assert (c1, c0) == (w0, 0.0)
    roots = np.roots([1.0, c2, c1])
    assert np.abs(roots) == pytest.approx([math.sqrt(w0)] * 2, rel=1e-12)
    assert -roots.real / np.abs(roots) == pytest.approx([zeta] * 2, rel=1e-12)


def numerical_jacobian(f, x, scale):
    x = np.array(x, dtype=float)
    columns = []
    for i in range(len(x)):
        dx = np.zeros_like(x)
        dx[i] = scale[i]
        columns.append((np.array(f(x + dx)) - np.array(f(x - dx))) / (2.0 * scale[i]))
    return np.column_stack(columns)


@pytest.mark.parametrize("actuator", ACTUATORS, ids=["paper", "other"])
@pytest.mark.parametrize("chain", [False, True], ids=["eq8", "eq34"])
@pytest.mark.parametrize("poles", [(100.0, 30.0), (300.0, 100.0)])
def test_extended_observer_error_poles_are_the_stated_ones(actuator, chain, poles):
    """Linearised at rest (F = 0, u = 0), the error dynamics of the extended observer have the model's
    oil-column pair and -eso_pole, -disturbance_pole, in both coordinates."""
    gains = extended_observer_gains(*poles, actuator, chain)
    rhs = extended_uncertain_observer_rhs if chain else extended_observer_rhs
    # error dynamics = Jacobian of the observer with y = x1 of the state (innovation zero at the point)
    jacobian = numerical_jacobian(lambda x: rhs(0.0, x, 0.0, 0.0, actuator, gains), [0.0, 0.0, 0.0, 0.0],
                                  [1e-3, 1e-3, 1e-3, 1e-3])
    w0, c_m = oil_column_stiffness(actuator), actuator.c / actuator.m
    expected = np.sort_complex(np.concatenate([np.roots([1.0, c_m, w0]), [-poles[0], -poles[1]]]))
    assert np.sort_complex(np.linalg.eigvals(jacobian)) == pytest.approx(expected, rel=1e-6)


def test_extended_observer_gains_map_the_chain_injection_through_eq_10():
    chain = extended_observer_gains(100.0, 30.0, P, True)
    x = extended_observer_gains(100.0, 30.0, P, False)
    assert chain == (130.0, 3000.0, 0.0, oil_column_stiffness(P) * 3000.0)
    ks_m, c_m = P.ks / P.m, P.c / P.m
    # injection in z3 = (ks/m)(x3 - x1) - (c/m) x2 of the x-gains is the chain's third gain
    assert ks_m * (x[2] - x[0]) - c_m * x[1] == pytest.approx(chain[2], abs=1e-9)
    assert (x[0], x[1], x[3]) == (chain[0], chain[1], chain[3])


# ---- the surface's dynamics and the law ---------------------------------------------------------

def chain_derivative(z, u, actuator):
    """dz/dt of eq. (11) for the chain coordinates z of the true plant (extending, u = Vin)."""
    ks_m, c_m = actuator.ks / actuator.m, actuator.c / actuator.m
    x = (z[0], z[1], z[0] + (actuator.m * z[2] + actuator.c * z[1]) / actuator.ks)
    dx = reduced_rhs(0.0, x, u, actuator)
    return (z[1], z[2], ks_m * (dx[2] - dx[0]) - c_m * dx[1])


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("z", [(1200.0, 300.0, -500.0), (800.0, 50.0, 2e4), (-3000.0, 10.0, 0.0)])
def test_the_law_gives_sdot_equal_minus_gamma_s_on_the_true_state(variant, z):
    """On the true state and the nominal plant, with y = z1, d = 0: ds/dt = -Gamma s for the variant's
    surface s = e3 + c2 e2 + c1 e1 + c0 sigma, the errors taken to the reference model."""
    p = ControllerParameters(disturbance_rejection=variant)
    surface = surface_gains(p)
    model, reference, sigma = (1150.0, 250.0, -300.0), (1200.0, 400.0, -800.0, -1600.0), 0.02
    u, s = robust_law(z, model, reference, z[0], sigma, 0.0, surface, p)
    assert z[1] > 0.0  # extending: the plant sees u
    dz = chain_derivative(z, u, P)
    f3 = model_jerk(model, reference, p.a)
    c2, c1, c0 = surface
    e = (model[0] - z[0], model[1] - z[1], model[2] - z[2])
    s_dot = (f3 - dz[2]) + c2 * e[2] + c1 * e[1] + c0 * e[0]
    assert s == e[2] + c2 * e[1] + c1 * e[0] + c0 * sigma
    assert s_dot == pytest.approx(-p.Gamma * s, rel=1e-7, abs=1e-6 * abs(c1 * e[0]))


def test_the_reference_model_has_a_triple_pole_at_minus_a():
    a = 10.0
    jacobian = numerical_jacobian(lambda f: (f[1], f[2], model_jerk(f, (0.0, 0.0, 0.0, 0.0), a)), [0.0] * 3, [1.0] * 3)
    assert np.linalg.eigvals(jacobian) == pytest.approx([-a] * 3, abs=1e-3)
    # it follows the reference exactly once it is on it
    reference = reference_signal(0.3, ReferenceParameters())
    assert model_jerk(reference[:3], reference, a) == reference[3]


# ---- continuous time ------------------------------------------------------------------------------

@pytest.mark.parametrize("observer", [0, 1])
def test_a_constant_disturbance_is_rejected_exactly_in_continuous_time(observer):
    """Constant reference, constant matched d2 = 2000 N/s and mismatched d1 = 50 N/s2: the paper's law
    keeps a steady error of about 8 N, both variants converge to the reference (solver tolerance)."""
    from ehsfmu.studies.continuous import simulate_closed_loop

    reference = ReferenceParameters(amplitude=0.0)
    errors = {}
    for variant in (0, 1, 2):
        solution = simulate_closed_loop(controller=ControllerParameters(observer=observer,
                                                                        disturbance_rejection=variant),
                                        reference=reference, stop_time=3.0, output_step=1e-3,
                                        disturbance=lambda t: (50.0, 2000.0))
        errors[variant] = abs(solution.error[-1])
    assert errors[0] > 5.0
    assert errors[1] < 1e-6 and errors[2] < 1e-6


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_continuous_form_covers_the_new_states(variant):
    p = ControllerParameters(disturbance_rejection=variant, xhat1_0=100.0, xhat2_0=5.0, xhat3_0=110.0)
    model = HOSMC(p)
    state = model.continuous_state()
    z0 = (100.0, 5.0, (P.ks * 10.0 - P.c * 5.0) / P.m)
    assert len(state) == 7 and state[4:] == z0 and state[3] == 0.0  # sigma or d-hat, then the reference model
    reference = reference_signal(0.1, ReferenceParameters())
    v_in, aux = model.continuous_output(state, 90.0, reference)
    derivative = model.continuous_rhs(state, 90.0, reference, aux)
    assert len(derivative) == 7
    assert derivative[4:] == (z0[1], z0[2], model_jerk(z0, reference, p.a))
    if variant == 1:
        assert derivative[3] == z0[0] - 90.0  # d sigma/dt = f - y
    assert model.continuous_estimate(state) == (100.0, 5.0, 110.0)
    assert model.continuous_surface(aux) == aux[1]


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_sampled_variant_converges_to_the_continuous_one_as_h_halves(variant):
    from ehsfmu.studies.continuous import simulate_closed_loop

    p = ControllerParameters(disturbance_rejection=variant)
    truth = simulate_closed_loop(controller=p, stop_time=0.5, output_step=1e-3)
    gaps = []
    for h in (1e-4, 5e-5):
        _, _, forces, _ = closed_loop(p, int(round(0.5 / h)), h)
        gaps.append(np.abs(forces[::int(round(1e-3 / h))] - truth.x[:, 0]).max())
    assert gaps[0] < 2e-3
    assert 1.7 < gaps[0] / gaps[1] < 2.3  # first order in h: the hold


# ---- anti-windup ------------------------------------------------------------------------------------

def test_the_integral_is_frozen_while_the_output_sits_at_its_limit():
    p = ControllerParameters(disturbance_rejection=1, saturate_output=True, Vmax=1.0, interpolate_measurement=False)
    controller = HOSMC(p)
    reference = (1200.0, 0.0, 0.0, 0.0)
    controller.model = (1200.0, 0.0, 0.0)  # far above the measured 0 N: the law asks for far more than 1 V
    assert controller.sample(0.0, reference) == 1.0 and controller.limited == 1
    controller.advance(1e-4)
    assert controller.sigma == 0.0  # frozen: the error (1200 N) pushes further into the limit
    controller.limited, controller.error = 1, -5.0
    controller.advance(1e-4)
    assert controller.sigma == 1e-4 * -5.0  # integrates when the error pulls out of the limit


def test_the_extended_observer_sees_the_clipped_input():
    """Anti-windup of variant 2: the extended observer integrates the step with the voltage after the limit."""
    p = ControllerParameters(disturbance_rejection=2, saturate_output=True, Vmax=1.0)
    controller = HOSMC(p)
    controller.model = (1200.0, 0.0, 0.0)
    assert controller.sample(0.0, (1200.0, 0.0, 0.0, 0.0)) == 1.0
    assert controller.u_applied == 1.0 and controller.limited == 1
    before = controller.estimate
    controller.advance(1e-4)
    controller.sample(0.0, (1200.0, 0.0, 0.0, 0.0))
    observer = rk4_timed(_interpolated, (*before, 0.0), 1e-4, 1, (0.0, 0.0, 1.0, P, controller.gains,
                                                                  extended_observer_rhs))
    assert controller.estimate == observer[:3] and controller.disturbance == observer[3]


def test_a_long_saturation_recovers_without_overshoot_from_windup():
    """Vmax = 4 V holds the output at the limit for about 1.6 s of the Fig. 3 transient (the reference model
    runs on, open loop); the plant then catches up without overshoot and both variants track within
    0.01 N from 2.2 s on."""
    for variant in VARIANTS:
        p = ControllerParameters(disturbance_rejection=variant, saturate_output=True, Vmax=4.0)
        _, _, forces, voltages = closed_loop(p, 30000)
        t = np.arange(len(forces)) * 1e-4
        errors = np.array([reference_signal(ti, ReferenceParameters())[0] for ti in t]) - forces
        assert 1.5 < t[np.abs(voltages) == 4.0].max() < 1.8
        assert errors.min() > -0.05, variant
        assert np.abs(errors[t >= 2.2]).max() < 0.01, variant


# ---- the FMUs of both editions ---------------------------------------------------------------------

EDITIONS = {"pythonfmu": "fmus", "native": "fmus/native"}
NEW_PARAMETERS = {"disturbance_rejection": ("Integer", "", 0), "surface_damping": ("Real", "1", 0.7),
                  "integral_pole": ("Real", "1/s", 30.0), "eso_pole": ("Real", "1/s", 100.0),
                  "disturbance_pole": ("Real", "1/s", 30.0), "interpolate_measurement": ("Boolean", "", True)}


class RawController:
    """The HOSMCController FMU of one edition driven call by call through fmpy, its log collected."""

    count = 0

    def __init__(self, built, edition):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from ehsfmu.cosim.instances import log_for, shared_callbacks

        path = str(built / EDITIONS[edition] / "HOSMCController.fmu")
        self.description = read_model_description(path)
        self.variables = {v.name: v for v in self.description.modelVariables}
        RawController.count += 1
        name = f"robust{RawController.count}"
        self.log = log_for(name)
        self.fmu = FMU2Slave(guid=self.description.guid, unzipDirectory=extract(path),
                             modelIdentifier="HOSMCController", instanceName=name)
        self.fmu.instantiate(loggingOn=False, callbacks=shared_callbacks())
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()

    def set(self, name, value):
        variable = self.variables[name]
        setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean}
        setter[variable.type]([variable.valueReference], [value])

    def errors(self):
        return [message for status, _, message in self.log if status >= 3]

    def close(self):
        status_of(self.fmu.terminate)  # an error before initialization (the FMU allows it only after)
        self.fmu.fmi2FreeInstance(self.fmu.component)


def status_of(call, *args):
    from fmpy.fmi1 import FMICallException

    try:
        call(*args)
    except FMICallException as error:
        return error.status
    return 0


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
def test_both_editions_declare_the_new_parameters_after_the_old_ones(built, edition):
    raw = RawController(built, edition)
    try:
        expected = INTERFACES["HOSMCController"].variables()
        assert [(v.name, v.valueReference) for v in raw.description.modelVariables] == \
            [(v.name, i) for i, v in enumerate(expected)]
        for name, (kind, unit, start) in NEW_PARAMETERS.items():
            variable = raw.variables[name]
            assert (variable.type, variable.causality, variable.variability) == (kind, "parameter", "fixed")
            text = str(variable.start).lower()
            assert (text in ("true", "1") if kind == "Boolean" else float(text) == start), (name, variable.start)
            if kind == "Real":
                assert (variable.unit or variable.declaredType and variable.declaredType.unit) == unit
            assert "allowed" in variable.description
    finally:
        raw.close()


BAD_VALUES = [("disturbance_rejection", 3,
               "allowed one of 0 (none), 1 (integral surface), 2 (extended-state observer)"),
              ("disturbance_rejection", -1, "allowed one of 0 (none)"),
              ("integral_pole", 0.0, "allowed range > 0, finite"), ("eso_pole", -1.0, "allowed range > 0, finite"),
              ("disturbance_pole", math.inf, "allowed range > 0, finite"),
              ("surface_damping", math.nan, "allowed range > 0, finite")]


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
@pytest.mark.parametrize("name,value,allowed", BAD_VALUES)
def test_a_bad_variant_parameter_gives_fmi2error_naming_its_range(built, edition, name, value, allowed):
    raw = RawController(built, edition)
    try:
        raw.set(name, value)
        assert status_of(raw.fmu.exitInitializationMode) == 3
        assert any(f"{name} = {value!r} is invalid: {allowed}" in m for m in raw.errors()), raw.log
    finally:
        raw.close()


@pytest.mark.fmu
@pytest.mark.parametrize("edition", EDITIONS)
@pytest.mark.parametrize("variant", VARIANTS)
def test_both_editions_step_a_variant_as_the_python_model(built, edition, variant):
    """The same 300 closed-loop steps through fmpy (the FMU) and in Python: the same voltages, exactly."""
    raw = RawController(built, edition)
    try:
        raw.set("disturbance_rejection", variant)
        refs = {n: raw.variables[n].valueReference for n in ("F_meas", "F_ref", "dF_ref", "d2F_ref", "d3F_ref",
                                                             "Vin")}
        plant, model = Plant(PlantParameters()), HOSMC(ControllerParameters(disturbance_rejection=variant))
        reference = ReferenceParameters()
        inputs = [refs[n] for n in ("F_meas", "F_ref", "dF_ref", "d2F_ref", "d3F_ref")]
        raw.fmu.setReal(inputs, [0.0, *reference_signal(0.0, reference)])
        assert status_of(raw.fmu.exitInitializationMode) == 0
        expected = model.sample(0.0, reference_signal(0.0, reference))
        assert raw.fmu.getReal([refs["Vin"]])[0] == expected
        for k in range(300):
            plant.advance(1e-4, expected)
            r = reference_signal((k + 1) * 1e-4, reference)
            model.advance(1e-4)
            expected = model.sample(plant.outputs()["F"], r)
            raw.fmu.setReal(inputs, [plant.outputs()["F"], *r])
            raw.fmu.doStep(k * 1e-4, 1e-4)
            assert raw.fmu.getReal([refs["Vin"]])[0] == expected, k
    finally:
        raw.close()


# ---- the targets at reduced size (native packages; the full study: ehsfmu.studies.robustness) ------

@pytest.fixture(scope="module")
def native_ssp(built):
    return built / "ssp" / "native"


@pytest.fixture(scope="module")
def nominal(native_ssp):
    from ehsfmu.studies.robustness import nominal_targets

    return {(r["scenario"], r["controller"], r["sampling_compensation"]): r for r in nominal_targets(native_ssp)}


TARGETS = {"fig3": 0.01, "fig6": 0.2, "uncertain": 0.05}


@pytest.mark.fmu
@pytest.mark.parametrize("compensated", [False, True], ids=["plain", "compensated"])
@pytest.mark.parametrize("scenario", TARGETS)
@pytest.mark.parametrize("name", ["HOSMC integral", "HOSMC ESO", "HOSMC integral (no output limit)",
                                  "HOSMC ESO (no output limit)"])
def test_nominal_targets_at_h_1e_4(nominal, scenario, name, compensated):
    row = nominal[(scenario, name, compensated)]
    assert row["status"] == "ok"
    assert row["max_error"] <= TARGETS[scenario]
    assert row["total_variation_vin"] <= 1.05 * row["reference_tv"]  # chattering-free


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["HOSMC integral (no output limit)", "HOSMC ESO (no output limit)"])
def test_no_more_voltage_than_the_papers_law_on_the_nominal_plant(nominal, name):
    paper = nominal[("fig3", "HOSMC", False)]
    assert (paper["max_error"], paper["peak_vin"]) == (3.094843515553066, 25.02480009745262)  # as before
    assert nominal[("fig3", name, False)]["peak_vin"] <= paper["peak_vin"]


def test_the_baselines_are_the_pi_tuned_at_the_step_and_the_classical_rule_pi():
    """The PI tuned at the study's step (the medians' reference) beside the classical-rule PI; PIOBC tuned
    where it was tuned at that step; a step without a tuned PI is an error naming the tuned steps."""
    from ehsfmu.studies.baselines import TUNED_PI, TUNED_PIOBC, tuned_pi, tuned_piobc
    from ehsfmu.studies.piobc_sets import paper_piobc
    from ehsfmu.studies.robustness import contenders, summary

    for step in TUNED_PI["ideal"]:
        by = {c.name: c for c in contenders(step=step)}
        assert (by["PI tuned"].kind, by["PI tuned"].overrides) == ("PI", tuned_pi(step))
        assert (by["PI (classical rule)"].kind, by["PI (classical rule)"].overrides) == ("PI", {})
        paper = by["PIOBC (paper's gains)"]  # the packages bind the tuned set: the paper's is set explicitly
        assert paper.overrides == paper_piobc() and paper.on_hf() == paper_piobc(limited=True)
        assert ("PIOBC tuned" in by) == (step in TUNED_PIOBC)
        if step in TUNED_PIOBC:
            assert by["PIOBC tuned"].overrides == tuned_piobc(step)
    with pytest.raises(ValueError, match="no PI gains tuned at h = 0.0003 s"):
        contenders(step=3e-4)
    rows = [{"controller": name, "draw": d, "status": "ok", "max_error": value * (d + 1)}
            for d in range(3) for name, value in (("PI tuned", 2.0), ("PI (classical rule)", 6.0))]
    table = {s["controller"]: s for s in summary(rows)}
    assert table["PI tuned"]["median_over_reference"] == 1.0
    assert table["PI (classical rule)"]["median_over_reference"] == 3.0


@pytest.mark.fmu
def test_monte_carlo_of_50_draws_meets_the_targets(native_ssp):
    """±20 % on ks, beta_e, m, c, K, A1, A2 of the plant, 50 draws, the same for all: every draw of both
    variants within 2 N (the target: 99 %), median at most a tenth of the classical-rule PI's and below the
    tuned PI's, no failure where the tuned PI ran."""
    from ehsfmu.studies.robustness import Contender, contenders, monte_carlo, summary

    entrants = [c for c in contenders() if c.kind != "PIOBC"]
    rows = monte_carlo(native_ssp, draws=50, seed=1, workers=2, entrants=entrants)
    table = {s["controller"]: s for s in summary(rows)}
    for pi in ("PI tuned", "PI (classical rule)"):
        assert table[pi]["failed"] == 0 and table[pi]["draws"] == 50
    for name in ("HOSMC integral", "HOSMC ESO"):
        assert table[name]["in_band"] >= 0.99, table[name]
        assert table[name]["median"] <= 0.1 * table["PI (classical rule)"]["median"], table[name]
        assert table[name]["median_over_reference"] < 1.0, table[name]
        assert table[name]["failed_where_reference_ran"] == 0
    assert table["HOSMC"]["in_band"] < 0.5  # the paper's law does not reject the plant's errors
    assert isinstance(entrants[0], Contender)


@pytest.mark.fmu
def test_on_the_hf_plant_the_variants_beat_pi(native_ssp):
    from ehsfmu.studies.robustness import hf_comparison

    rows = {r["controller"]: r for r in hf_comparison(native_ssp, unlimited=False)}
    assert all(rows[n]["status"] == "ok" for n in ("HOSMC integral", "HOSMC ESO", "PI tuned", "PI (classical rule)"))
    assert rows["HOSMC integral"]["max_error"] <= 2.0  # the stretch target
    assert rows["HOSMC ESO"]["max_error"] <= rows["PI (classical rule)"]["max_error"]
    for name in ("HOSMC integral", "HOSMC ESO"):
        assert rows[name]["max_error"] <= rows["PI tuned"]["max_error"], rows[name]
    # the tuned PI's row of docs/robustness.md's EHSPlantHF table, to its printed digits
    tuned = rows["PI tuned"]
    assert is_printed_as(tuned["max_error"], "0.492") and is_printed_as(tuned["total_variation_vin"], "24.7"), tuned


def test_the_summary_counts_the_draws_a_controller_chatters_on_where_the_rows_carry_it():
    from ehsfmu.studies.robustness import report, summary

    rows = [{"controller": "PI tuned", "draw": d, "status": "ok", "max_error": 1.0, "saturated_share": share}
            for d, share in enumerate((0.0, 0.002, 0.0, 0.5))]
    (pi,) = summary(rows)
    assert pi["chatters"] == 2  # a sample at the valve's limit after 2 s: metrics.chatters
    (bare,) = summary([{k: v for k, v in row.items() if k != "saturated_share"} for row in rows])
    assert bare["chatters"] is None and "| 0 | 0 | – | 1 |" in report([bare], [], [], {})


@pytest.mark.fmu
def test_a_monte_carlo_under_a_sensor_gives_each_draw_its_own_noise(native_ssp):
    from ehsfmu.studies.robustness import Contender, monte_carlo

    entrants = [Contender("PI tuned", "PI", {"controller.Kp": 0.4, "controller.Ki": 80.0})]
    plain, ideal, noisy = (monte_carlo(native_ssp, draws=2, seed=0, step=1e-3, stop=3.0, entrants=entrants,
                                       sensor=sensor) for sensor in (None, "ideal", "noisy"))
    assert [r["max_error"] for r in ideal] == [r["max_error"] for r in plain]  # the perfect sensor: bit for bit
    assert all(n["max_error"] > 3.0 * p["max_error"] for n, p in zip(noisy, plain))
    with pytest.raises(ValueError, match="unknown sensor condition 'nope'"):
        monte_carlo(native_ssp, draws=1, step=1e-3, stop=3.0, entrants=entrants, sensor="nope")
