"""The page in the first hour: its default tuning ranges hold the tuned values, a result at the edge of its range
says so, and what it says of ``ehsfmu simulate``'s limit is what simulate does."""
from __future__ import annotations

import pytest
from page_texts import texts as _texts

pytest.importorskip("dash", reason="the tuning page needs the [app] extra (dash)")


@pytest.mark.fmu
def test_the_default_tuning_ranges_of_the_pi_hold_every_tuned_gain(native_ssp):
    from ehsfmu.app.page import package_controls, slider_range, tune_range
    from ehsfmu.studies.baselines import TUNED_PI

    controls = {c.key: c for c in package_controls(str(native_ssp.with_name("EHSForceControl_PI.ssp")), None)}
    for key in ("controller.Kp", "controller.Ki"):
        low, high = tune_range(controls[key])
        tuned = [values[key] for by_step in TUNED_PI.values() for values in by_step.values()]
        assert low <= min(tuned) / 2 and max(tuned) * 2 <= high, (key, low, high, tuned)
        controls[key].parse(low), controls[key].parse(high)  # both ends allowed values
    # a parameter never tuned keeps its slider's span: a decade either side of its value
    eps = {c.key: c for c in package_controls(str(native_ssp), None)}["controller.eps"]
    assert tune_range(eps) == pytest.approx(tuple(10.0 ** v for v in slider_range(eps)))


def test_a_tuned_value_at_an_end_of_its_range_is_named_with_the_end():
    from ehsfmu.app.tuner import edges
    from ehsfmu.studies.tuning import Bound

    ki, kp = Bound("controller.Ki", 0.0671, 6.71), Bound("controller.Kp", 0.1, 1.0)
    assert edges([ki, kp], {"controller.Ki": 6.70, "controller.Kp": 0.5}) == [
        "controller.Ki = 6.7 is at the top of its range 0.0671:6.71; the best may lie beyond it: widen the range "
        "and tune again"]
    assert edges([kp], {"controller.Kp": 0.1005})[0].startswith("controller.Kp = 0.1005 is at the bottom")
    assert edges([ki, kp], {"controller.Ki": 1.0, "controller.Kp": 0.5}) == []


def test_the_result_shown_names_a_value_at_the_edge(monkeypatch):
    from types import SimpleNamespace

    from ehsfmu.app.tune_action import result_children

    job = SimpleNamespace(error=None, outcome={"feasible": True, "line": "best: --set controller.Ki=5.28 (...)",
                                               "edges": ["controller.Ki = 5.28 is at the top of its range 0.5:5.3"]})
    texts = _texts(result_children(job, applied=True))
    assert texts[0].startswith("best: ") and texts[1] == "controller.Ki = 5.28 is at the top of its range 0.5:5.3"


def test_the_page_states_the_step_limit_of_simulate_as_it_is():
    from ehsfmu.app.page import parse_grid
    from ehsfmu.cosim.master import MAX_STEPS

    step, stop, refusals = parse_grid("1e-6", "3000")
    assert stop is None and "no such limit" not in refusals["stop"]
    assert f"ehsfmu simulate runs up to {MAX_STEPS:.0e}" in refusals["stop"]


@pytest.mark.fmu
def test_the_tuning_page_doc_states_the_default_ranges_and_tunes_default_draws(root, native_ssp):
    from ehsfmu.app.page import package_controls, slider_range, tune_range
    from ehsfmu.studies.baselines import TUNED_PI
    from ehsfmu.studies.tuning import DEFAULT_DRAWS, DEFAULT_TRIALS

    page = " ".join((root / "docs" / "tuning-page.md").read_text().split())
    assert f"against `ehsfmu tune`'s {DEFAULT_DRAWS} draws, 10 s and {DEFAULT_TRIALS} trials" in page
    ki = {c.key: c for c in package_controls(str(native_ssp.with_name("EHSForceControl_PI.ssp")), None)}["controller.Ki"]
    low, high = tune_range(ki)
    tuned = [values["controller.Ki"] for by_step in TUNED_PI.values() for values in by_step.values()]
    span = tuple(10.0 ** v for v in slider_range(ki))
    assert f"range is no longer {span[0]:.3g}-{span[1]:.3g} around its classical-rule {ki.value:g}" in page
    assert span[1] < min(tuned) / 2 and high >= 2 * max(tuned) and low == pytest.approx(span[0])
    assert f"far below the tuned gains ({min(tuned):.0f}-{max(tuned):.0f} V/(N s) over the steps and sensors tuned)" in page


@pytest.mark.fmu
def test_a_sensor_condition_chosen_on_the_page_fills_the_sensors_fields_and_the_run_applies_them(native_ssp):
    from ehsfmu.app.page import RefusedRequest, overrides, package_controls, parse_values, with_sensor_condition
    from ehsfmu.studies.sensors import SENSOR_CONDITIONS

    package = str(native_ssp.with_name("EHSForceControl_Sampled.ssp"))
    controls = package_controls(package, None)
    assert with_sensor_condition(controls, "ideal") == controls  # the packages' own sensor is the ideal one
    chosen = with_sensor_condition(controls, "rig")
    shown = {c.key: c.value for c in chosen}
    assert shown["sensor.noise_std"] == 0.5 and shown["sensor.delay_samples"] == 1
    assert shown["controller.sensor_noise"] == pytest.approx(SENSOR_CONDITIONS["rig"].told_noise)
    # the fields hold the condition's values: against the scenario's controls they are what --set would say
    values, errors = parse_values(controls, {c.key: c.value for c in chosen})
    assert not errors
    assert overrides(controls, values) == SENSOR_CONDITIONS["rig"].settings()
    with pytest.raises(RefusedRequest, match="sensor 'strain-gauge' is not a sensor condition: choose one of ideal"):
        with_sensor_condition(controls, "strain-gauge")
    pi = package_controls(str(native_ssp.with_name("EHSForceControl_PI.ssp")), None)
    assert {c.key for c in with_sensor_condition(pi, "noisy") if c.value != {d.key: d.value for d in pi}[c.key]} == \
        {"sensor.noise_std"}  # the PI is told nothing
