"""Tier 1: the baseline controllers (PIOBC reconstruction, industrial PI) as pure models."""
from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from ehsfmu.models.backstepping import PIOBC, backstepping_control, error_matrix
from ehsfmu.studies.continuous_compiled import solve_closed_loop
from ehsfmu.models.integrators import rk4_advance
from ehsfmu.studies.controllers import CONTROLLERS, controller_kind, kind_of_parameters
from ehsfmu.studies.metrics import tracking_metrics
from ehsfmu.models.observers import pio_gains, pio_rhs
from ehsfmu.models.parameters import ActuatorParameters, ControllerParameters, PIOBCParameters, PIParameters, PlantParameters
from ehsfmu.models.pi_control import PIForceController, pi_tuning
from ehsfmu.models.plant import Plant, coupling_gains, reduced_rhs
from ehsfmu.models.reference import sine_reference

P = ActuatorParameters()
PAPER_L1, PAPER_L2 = (0.181, 0.016, 0.104), (0.0, 0.0, 1e4)


def _pio_error_matrix(gains, force=1200.0):
    """Linearised error dynamics of the PIO, state (x - xhat, integral of y - yhat)."""
    (l1, l2, l3), (i1, i2, i3) = gains
    g1_, _ = coupling_gains(force, P)
    ks_m, c_m = P.ks / P.m, P.c / P.m
    return np.array([[-l1, 1.0, 0.0, -i1],
                     [-ks_m - l2, -c_m, ks_m, -i2],
                     [-l3, -g1_, 0.0, -i3],
                     [1.0, 0.0, 0.0, 0.0]])


def test_paper_gains_are_the_defaults():
    p = PIOBCParameters()
    assert (p.L1_1, p.L1_2, p.L1_3) == PAPER_L1
    assert (p.L2_1, p.L2_2, p.L2_3) == PAPER_L2
    assert (p.k1, p.k2, p.k3) == (1.5, 1.0, 1.0)


def test_pio_gains_in_si_units_follow_the_scaling():
    (l, i) = pio_gains(PAPER_L1, PAPER_L2, 1e-3, P)
    assert l == pytest.approx((181.0, 1.6e4, 0.104 * P.A1 / 1e-3))
    assert i == pytest.approx((0.0, 0.0, 1e4 * P.A1 / 1e-6))


def test_pio_with_the_default_scaling_is_stable_and_damps_the_slow_modes():
    poles = np.linalg.eigvals(_pio_error_matrix(pio_gains(PAPER_L1, PAPER_L2, 1e-3, P)))
    slow = poles[np.abs(poles) < 1000.0]
    assert poles.real.max() < -40.0
    assert len(slow) == 2 and np.all(-slow.real / np.abs(slow) > 0.3)


def test_the_default_scaling_has_the_fastest_slowest_pole_among_natural_readings():
    omega_h = math.sqrt(P.ks / P.m * (1.0 + coupling_gains(1200.0, P)[0]))
    time_units = (1.0, 1e-1, 1e-2, 1e-3, 1e-4, 1.0 / omega_h, math.sqrt(P.m / P.ks))
    third_state = (1.0, P.A1, P.A1 * 1e5, P.A1 * 1e6)    # force, load pressure in Pa, bar, MPa

    def slowest(unit, n3):
        proportional = (PAPER_L1[0], PAPER_L1[1], PAPER_L1[2] * n3 / P.A1)
        integral = (0.0, 0.0, PAPER_L2[2] * n3 / P.A1)
        return np.linalg.eigvals(_pio_error_matrix(pio_gains(proportional, integral, unit, P))).real.max()

    default = slowest(1e-3, P.A1)
    assert all(default <= slowest(u, n) + 1e-9 for u, n in itertools.product(time_units, third_state))


def test_pio_read_in_plain_si_units_barely_corrects():
    poles = np.linalg.eigvals(_pio_error_matrix(pio_gains(PAPER_L1, (0, 0, 1e4 / P.A1), 1.0, P)))
    assert -0.2 < poles.real.max() < 0.0


def test_pio_rhs_is_the_model_plus_the_injections():
    state, y, u = (1000.0, 50.0, 1010.0, 0.3), 1001.0, 0.2
    gains = pio_gains(PAPER_L1, PAPER_L2, 1e-3, P)
    derivative = pio_rhs(0.0, state, y, u, P, gains)
    model = reduced_rhs(0.0, state[:3], u, P)
    (l, i) = gains
    for k in range(3):
        assert derivative[k] == pytest.approx(model[k] + l[k] * (y - state[0]) + i[k] * state[3], rel=1e-12)
    assert derivative[3] == y - state[0]


def test_error_matrix_has_the_stated_poles_and_a_negative_definite_symmetric_part():
    m = np.array(error_matrix(PIOBCParameters()))
    assert sorted(np.linalg.eigvals(m).real) == pytest.approx([-1.258, -1.121, -1.121], abs=1e-3)
    assert np.linalg.eigvalsh(0.5 * (m + m.T)).max() < 0.0


@pytest.mark.parametrize("unit", [1.0, 0.06, 0.01])
def test_backstepping_on_the_true_state_gives_the_designed_error_dynamics(unit):
    p = PIOBCParameters(control_time_unit=unit)
    def closed_loop(t, x):
        reference = sine_reference(t, 1200.0, 200.0, 2.0)
        u = backstepping_control(x, reference, p)
        v_in = u / P.gamma if x[1] < 0.0 else u
        return reduced_rhs(t, x, v_in, P)

    stop = 2.0 * unit
    sol = solve_ivp(closed_loop, (0.0, stop), (0.0, 0.0, 0.0), method="DOP853", rtol=1e-10, atol=1e-8,
                    dense_output=True)
    assert sol.success

    def scaled_error(t, x):
        r = sine_reference(t, 1200.0, 200.0, 2.0)
        ks_m, c_m = P.ks / P.m, P.c / P.m
        z = (x[0], x[1], ks_m * (x[2] - x[0]) - c_m * x[1])
        k1, k2 = p.k1 / unit, p.k2 / unit
        e1 = z[0] - r[0]
        e2 = z[1] - (r[1] - k1 * e1)
        dalpha1 = r[2] - k1 * (z[1] - r[1])
        e3 = z[2] - (dalpha1 - e1 / unit ** 2 - k2 * e2)
        return np.array([e1, unit * e2, unit ** 2 * e3])

    predicted = scipy.linalg.expm(np.array(error_matrix(p)) * stop / unit) @ scaled_error(0.0, (0.0, 0.0, 0.0))
    assert scaled_error(stop, sol.sol(stop)) == pytest.approx(predicted, rel=1e-5, abs=1e-6)


def test_piobc_sampled_controller_holds_the_clipped_voltage_for_its_observer():
    controller = PIOBC(PIOBCParameters(saturate_output=True, Vmax=2.0, control_time_unit=1e-3))
    v_in = controller.sample(0.0, (1200.0, 400.0, 0.0, -1600.0))
    assert abs(v_in) == 2.0
    assert controller.u_applied == (v_in * P.gamma if controller.estimate[1] < 0.0 else v_in)
    controller.advance(1e-4)
    expected = rk4_advance(pio_rhs, (0.0, 0.0, 0.0, 0.0), 1e-4, 1, (0.0, controller.u_applied, P, controller.gains))
    assert controller.estimate == expected


def test_pi_tuning_gives_the_stated_gain_margin_and_the_defaults():
    kp, ki = pi_tuning(P)
    g1_, g2_ = coupling_gains(1200.0, P)
    ks_m, c_m = P.ks / P.m, P.c / P.m
    omega_h = math.sqrt(ks_m * (1.0 + g1_))
    plant = lambda s: ks_m * g2_ / (s * (s * s + c_m * s + omega_h ** 2))  # noqa: E731
    loop_retracting = abs(kp * P.gamma * plant(1j * omega_h))
    assert loop_retracting == pytest.approx(0.5, rel=1e-9)
    assert np.angle(plant(1j * omega_h), deg=True) == pytest.approx(-180.0, abs=1e-6) or \
        np.angle(plant(1j * omega_h), deg=True) == pytest.approx(180.0, abs=1e-6)
    defaults = PIParameters()
    assert (defaults.Kp, defaults.Ki) == (round(kp, 3), round(ki, 3))


def test_pi_integrates_and_stops_winding_up_at_the_limit():
    controller = PIForceController(PIParameters(Kp=0.1, Ki=2.0, saturate_output=True, Vmax=10.0))
    assert controller.sample(1000.0, (1050.0, 0, 0, 0)) == pytest.approx(5.0)
    controller.advance(0.01)
    assert controller.integral == pytest.approx(1.0)
    assert controller.sample(0.0, (1200.0, 0, 0, 0)) == 10.0
    controller.advance(1.0)
    assert controller.integral == pytest.approx(1.0)          # frozen: the error pushes into the limit
    assert controller.sample(1300.0, (1200.0, 0, 0, 0)) == pytest.approx(-9.0)
    controller.advance(0.5)
    assert controller.integral == pytest.approx(1.0 - 100.0)  # integrates out of the limit again


def test_pi_without_limit_is_linear():
    controller = PIForceController(PIParameters(Kp=0.2, Ki=1.0, saturate_output=False))
    assert controller.sample(0.0, (1200.0, 0, 0, 0)) == pytest.approx(240.0)


def _pi_run(params: PIParameters, steps: int = 3000, step: float = 1e-4) -> list[float]:
    """The PI on the paper's plant, fig3's reference: the held voltage of every step."""
    plant, controller, outputs = Plant(PlantParameters()), PIForceController(params), []
    for k in range(steps):
        v_in = controller.sample(plant.outputs()["F"], sine_reference(k * step, 1200.0, 200.0, 2.0))
        outputs.append(v_in)
        plant.advance(step, v_in)
        controller.advance(step)
    return outputs


def test_pi_without_its_filter_is_the_unfiltered_law_bit_for_bit():
    params = PIParameters(Kp=0.4, Ki=80.0)
    assert params.filter_cutoff == 0.0
    plant, controller = Plant(PlantParameters()), PIForceController(params)
    integral = 0.0
    for k in range(2000):
        force, reference = plant.outputs()["F"], sine_reference(k * 1e-4, 1200.0, 200.0, 2.0)
        error = reference[0] - force
        expected = min(max(params.Kp * error + integral, -params.Vmax), params.Vmax)
        v_in = controller.sample(force, reference)
        assert v_in == expected and controller.error == error  # the law of the docstring, no rounding apart
        if not ((v_in == params.Vmax and error > 0.0) or (v_in == -params.Vmax and error < 0.0)):
            integral += params.Ki * error * 1e-4
        plant.advance(1e-4, v_in)
        controller.advance(1e-4)
        assert controller.integral == integral


def test_pi_filter_follows_a_step_of_the_reading_as_the_continuous_low_pass_at_the_samples():
    cutoff, step = 20.0, 1e-3
    controller = PIForceController(PIParameters(Kp=1.0, Ki=0.0, saturate_output=False, filter_cutoff=cutoff))
    assert controller.sample(0.0, (0.0, 0, 0, 0)) == 0.0  # starts at the first reading
    controller.advance(step)
    for k in range(1, 200):
        filtered = -controller.sample(100.0, (0.0, 0, 0, 0))
        assert filtered == pytest.approx(100.0 * (1.0 - math.exp(-2.0 * math.pi * cutoff * k * step)), rel=1e-12)
        controller.advance(step)
    assert filtered == pytest.approx(100.0, rel=1e-9)  # unit gain at rest


def test_pi_filter_starts_at_the_first_reading_and_a_repeated_sample_changes_nothing():
    controller = PIForceController(PIParameters(Kp=1.0, Ki=10.0, filter_cutoff=5.0))
    assert controller.sample(1150.0, (1200.0, 0, 0, 0)) == 10.0  # the reading itself: 50 N, limited
    controller.advance(1e-3)
    first = controller.sample(1210.0, (1200.0, 0, 0, 0))
    assert controller.sample(1210.0, (1200.0, 0, 0, 0)) == first and controller.filtered_before == 1150.0
    assert 1150.0 < controller.filtered < 1210.0


def test_pi_filter_lowers_the_noise_reaching_the_valve_and_lags_the_reference():
    rng = np.random.default_rng(0)
    noise = rng.normal(0.0, 1.0, 2000)

    def valve_noise(cutoff):
        controller = PIForceController(PIParameters(Kp=0.4, Ki=0.0, saturate_output=False, filter_cutoff=cutoff))
        out = []
        for value in noise:
            out.append(controller.sample(value, (0.0, 0, 0, 0)))
            controller.advance(1e-3)
        return float(np.std(out[100:]))

    assert valve_noise(0.0) == pytest.approx(0.4, rel=0.05)
    assert valve_noise(20.0) < 0.4 * valve_noise(0.0)  # 20 Hz of a 500 Hz band: about sqrt(2 pi 20 h / 2)
    assert valve_noise(1e5) == pytest.approx(valve_noise(0.0), rel=1e-9)  # a cutoff far above Nyquist passes


def test_pi_filter_on_the_plant_runs_finite_and_differs_from_the_unfiltered_pi():
    unfiltered, filtered = (_pi_run(PIParameters(Kp=0.4, Ki=80.0, filter_cutoff=fc), steps=1500, step=1e-3)
                            for fc in (0.0, 200.0))
    assert all(math.isfinite(v) for v in filtered) and filtered[0] == unfiltered[0]  # the reading itself first
    late = slice(1000, None)  # past the start's saturation: the filter's lag shows in the voltage
    assert max(abs(a - b) for a, b in zip(filtered[late], unfiltered[late])) > 1e-4


def test_the_continuous_pi_refuses_a_filter_it_does_not_have():
    with pytest.raises(ValueError, match="filter_cutoff = 5.0 Hz: the continuous-time PI has no low-pass"):
        PIForceController(PIParameters(filter_cutoff=5.0)).continuous_state()


def test_registry_maps_fmus_and_parameters_to_kinds():
    assert controller_kind("resources/PIOBCController.fmu").name == "PIOBC"
    assert kind_of_parameters(PIParameters()).model is PIForceController
    assert kind_of_parameters(ControllerParameters()) is CONTROLLERS["HOSMC"]
    with pytest.raises(ValueError, match="not a controller FMU"):
        controller_kind("resources/EHSPlant.fmu")


def test_invalid_baseline_parameters_name_the_field():
    with pytest.raises(ValueError, match=r"^control_time_unit = 0.0 is invalid: allowed range > 0"):
        PIOBCParameters(control_time_unit=0.0)
    with pytest.raises(ValueError, match=r"^Kp = -1.0 is invalid: allowed range >= 0"):
        PIParameters(Kp=-1.0)
    with pytest.raises(ValueError, match=r"^k2 = nan is invalid"):
        PIOBCParameters(k2=math.nan)


# --- continuous time: the designs without sampling ----------------------------------------------

@pytest.fixture(scope="module")
def continuous_runs():
    runs = {}
    for name, controller in (("HOSMC", ControllerParameters()), ("PIOBC", PIOBCParameters()),
                             ("PIOBC SI", PIOBCParameters(control_time_unit=1.0))):
        sol = solve_closed_loop(controller=controller, stop_time=6.0, output_step=1e-3)
        runs[name] = (sol, tracking_metrics(sol.time, sol.reference[:, 0], sol.x[:, 0], sol.v_in))
    return runs


def test_continuous_piobc_tracks_exactly_after_its_transient(continuous_runs):
    sol, metrics = continuous_runs["PIOBC"]
    assert metrics.max_error < 1e-4
    assert np.abs(sol.estimation_error)[sol.time >= 0.2].max() < 1e-6


def test_continuous_piobc_read_in_si_units_converges_slowly(continuous_runs):
    _, si = continuous_runs["PIOBC SI"]
    _, hosmc = continuous_runs["HOSMC"]
    assert 2.5 < si.time_into_1pct < 4.5 and si.peak_vin < 5.0
    assert hosmc.time_into_1pct < si.time_into_1pct


def test_continuous_piobc_at_the_default_time_unit_converges_sooner_than_hosmc_with_more_voltage(continuous_runs):
    _, piobc = continuous_runs["PIOBC"]
    _, hosmc = continuous_runs["HOSMC"]
    assert piobc.time_into_1pct < hosmc.time_into_1pct
    assert piobc.peak_vin > 2.0 * hosmc.peak_vin


def test_continuous_pi_and_the_sampled_pi_agree_as_the_step_shrinks():
    params = PIParameters()
    sol = solve_closed_loop(controller=params, stop_time=1.0, output_step=1e-4)

    errors = []
    for step in (4e-4, 2e-4, 1e-4):
        plant, controller = Plant(PlantParameters()), PIForceController(params)
        n = int(round(1.0 / step))
        force = 0.0
        v_in = controller.sample(force, sine_reference(0.0, 1200.0, 200.0, 2.0))
        for k in range(n):
            plant.advance(step, v_in)
            controller.advance(step)
            force = plant.outputs()["F"]
            v_in = controller.sample(force, sine_reference((k + 1) * step, 1200.0, 200.0, 2.0))
        errors.append(abs(force - sol.x[-1, 0]))
    assert errors[2] < errors[1] < errors[0]
    assert errors[2] < 0.6 * errors[1]


@pytest.mark.parametrize("kind", ["PIOBC", "PI"])
def test_sampled_models_reset_to_bit_identical_runs(kind):
    model = CONTROLLERS[kind].model(CONTROLLERS[kind].parameters())

    def run():
        plant, outputs = Plant(PlantParameters()), []
        for k in range(2000):
            v_in = model.sample(plant.outputs()["F"], sine_reference(k * 1e-4, 1200.0, 200.0, 2.0))
            outputs.append(v_in)
            plant.advance(1e-4, v_in)
            model.advance(1e-4)
        return outputs

    first = run()
    model.reset()
    assert run() == first
    assert all(math.isfinite(v) for v in first)



DOCS = Path(__file__).resolve().parents[1] / "docs"


def _tuning_page_rows() -> dict[float, tuple[str, str, str]]:
    """The rows of the tuned-PI table of docs/tuning.md's "Measured" section: ``{h: (Kp, Ki, worst)}`` as printed."""
    measured = (DOCS / "tuning.md").read_text(encoding="utf-8").split("## Measured", 1)[1]
    rows = re.findall(r"^\| (\d(?:\.\d+)?e-\d) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|", measured, flags=re.M)
    return {float(h): (kp, ki, worst) for h, kp, ki, worst in rows}


def test_the_tuned_pi_holds_the_gains_the_tuning_page_measured():
    """TUNED_PI is the table docs/tuning.md prints for ``ehsfmu tune`` with its default 32 draws, digit for digit."""
    from ehsfmu.studies.baselines import TUNED_PI

    rows, ideal = _tuning_page_rows(), TUNED_PI["ideal"]
    assert sorted(rows) == sorted(ideal)
    for step, (kp, ki, worst) in rows.items():
        assert (ideal[step]["controller.Kp"], ideal[step]["controller.Ki"], ideal[step]["worst"]) == \
            (float(kp), float(ki), float(worst)), step


def _sensor_rows() -> dict[tuple[str, float], tuple[str, str, str, str]]:
    """The rows of docs/tuning.md's table of the PI tuned per sensor: ``{(condition, h): (Kp, Ki, cutoff, worst)}``."""
    section = (DOCS / "tuning.md").read_text(encoding="utf-8").split("### The PI tuned for a sensor", 1)[1]
    section = section.split("\n#", 1)[0]
    rows = re.findall(r"^\| ([a-z0-9-]+) \| (\d(?:\.\d+)?e-\d) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|",
                      section, flags=re.M)
    return {(name, float(h)): (kp, ki, cutoff, worst) for name, h, kp, ki, cutoff, worst in rows}


def test_the_pi_tuned_per_sensor_is_the_tuning_page_s_table_and_every_condition_is_a_named_one():
    from ehsfmu.studies.baselines import TUNED_PI, TUNED_PI_SENSOR_STEPS, tuned_pi
    from ehsfmu.studies.sensors import SENSOR_CONDITIONS

    assert set(TUNED_PI) <= set(SENSOR_CONDITIONS) and "ideal" in TUNED_PI
    rows = _sensor_rows()
    tuned = {(name, step): values for name, table in TUNED_PI.items() if name != "ideal"
             for step, values in table.items()}
    assert sorted(rows) == sorted(tuned) and rows
    for key, (kp, ki, cutoff, worst) in rows.items():
        values = tuned[key]
        assert (values["controller.Kp"], values["controller.Ki"], values["controller.filter_cutoff"],
                values["worst"]) == (float(kp), float(ki), float(cutoff), float(worst)), key
        assert tuned_pi(key[1], key[0]) == {k: v for k, v in values.items() if k != "worst"}
    for name, steps in TUNED_PI_SENSOR_STEPS.items():
        assert steps == tuple(sorted(TUNED_PI[name]))
    untuned = next(name for name in SENSOR_CONDITIONS if name not in TUNED_PI or 1e-4 not in TUNED_PI[name])
    with pytest.raises(ValueError, match=f"{untuned}"):
        tuned_pi(1e-4, untuned)
    with pytest.raises(ValueError, match="unknown sensor condition 'nope'"):
        tuned_pi(1e-3, "nope")


def test_every_tuned_pi_the_docs_quote_is_the_one_of_the_studies():
    """Each pair of PI gains the pages quote with six digits (``controller.Kp=...,controller.Ki=...`` or
    ``Kp ..., Ki ...``) is the tuned PI of some step: a page left with other gains compares another baseline."""
    from ehsfmu.studies.baselines import TUNED_PI

    tuned = {(values["controller.Kp"], values["controller.Ki"]) for table in TUNED_PI.values()
             for values in table.values()}
    pattern = re.compile(r"Kp[= ](0\.\d{5,})(?: V/N)?(?:,| --set) ?(?:controller\.)?Ki[= ]([\d.]+)")
    quoted = {}
    for page in [*DOCS.glob("*.md"), DOCS.parent / "README.md"]:
        for kp, ki in pattern.findall(page.read_text(encoding="utf-8")):
            quoted.setdefault((float(kp), float(ki)), set()).add(page.name)
    assert len(quoted) >= 2  # the pages quote the tuned PI at 1e-4 s and 1e-3 s
    assert {pair: pages for pair, pages in quoted.items() if pair not in tuned} == {}


def test_the_rate_study_s_tuned_pi_is_the_one_tuned_for_its_sensor():
    from ehsfmu.studies.baselines import tuned_pi
    from ehsfmu.studies.rate import FORMS

    tuned = next(form for form in FORMS if form.name == "tuned PI")
    assert tuned.values(1e-3) == tuned_pi(1e-3) == tuned.values(1e-3, "ideal")
    assert tuned.values(1e-3, "noisy") == tuned_pi(1e-3, "noisy") != tuned_pi(1e-3)
    assert tuned.values(1e-3, "noisy")["controller.filter_cutoff"] > 0.0
    classical = next(form for form in FORMS if form.name == "classical PI")
    assert classical.values(1e-3, "noisy") == {}  # the packages' default gains whatever the sensor
