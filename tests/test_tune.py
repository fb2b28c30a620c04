"""``ehsfmu tune`` and ``--parameters``: reproducible, constrained, and its pasted result reproduces its worst case.

Small on purpose: one perturbed plant, 3 s runs at h = 1e-3 s, a few trials, the native packages.
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from ehsfmu.cli import main
from ehsfmu.studies.metrics import MetricsSink, chatters, tracking_metrics
from ehsfmu.studies.tuning import (DEFAULT_DRAWS, INFEASIBLE, Bound, Case, TuningError, _population, converged,
                                   default_cases, draw_cases, evaluate, holdout_cases, noise_seed, parse_bound,
                                   reference_need, tune, with_sensor)

pytestmark = pytest.mark.fmu

STOP, STEP = 3.0, 1e-3
GAINS = [Bound("controller.Kp", 0.05, 1.0), Bound("controller.Ki", 1.0, 200.0)]


@pytest.fixture(scope="module")
def pi(built):
    path = built / "ssp" / "native" / "EHSForceControl_PI.ssp"
    if not path.is_file():
        pytest.skip("the native edition was not built (no C compiler)")
    return path


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "ehsfmu.cli", *map(str, args)], capture_output=True, text=True)


def _small_tune(cases, seed, bounds=GAINS, trials=10):
    return tune(cases, bounds, steps=(STEP,), seed=seed, trials=trials, stop=STOP, workers=1)


# --- pure parts -----------------------------------------------------------------------------------

def test_a_range_spanning_a_hundredfold_above_zero_is_searched_on_log10():
    assert Bound("c.x", 1.0, 100.0).log and Bound("c.x", 1.0, 100.0).search_range == (0.0, 2.0)
    assert not Bound("c.x", 0.0, 100.0).log and not Bound("c.x", 1.0, 99.0).log
    assert Bound("c.x", 1.0, 100.0).value(1.0) == 10.0 and Bound("c.x", 1.0, 100.0).value(3.0) == 100.0
    assert parse_bound(" controller.Ki=1e-1:2.5e2 ") == Bound("controller.Ki", 0.1, 250.0)


@pytest.mark.parametrize("text", ["controller.Kp", "controller.Kp=1", "Kp=0:1", "controller.Kp=a:1",
                                  "controller.Kp=2:1", "controller.Kp=1:1", "controller.Kp=0:inf", ".Kp=0:1"])
def test_a_bad_range_is_refused(text):
    with pytest.raises(TuningError, match="expected COMPONENT.NAME=LOW:HIGH"):
        parse_bound(text)


def test_chatter_is_a_sample_at_the_valve_s_limit_after_the_window_whatever_the_travel():
    import numpy as np

    time = np.arange(0.0, 4.0, 1e-3)
    reference = np.full_like(time, 1200.0)
    rng = np.random.default_rng(0)
    noisy = 2.0 + 3.0 * rng.standard_normal(time.size).clip(-2.5, 2.5)  # 9.5 V at most: travel, no limit
    clipped_start = np.where(time < 1.0, 10.0, noisy)                    # at the limit in the start only
    touching = noisy.copy()
    touching[-1] = -10.0                                                 # one sample at -Vmax after 2 s
    quiet = tracking_metrics(time, reference, reference, noisy, limit=10.0)
    assert quiet.total_variation_vin > 5e3 and quiet.saturated_share == 0.0 and not chatters(quiet)
    assert not chatters(tracking_metrics(time, reference, reference, clipped_start, limit=10.0))
    touched = tracking_metrics(time, reference, reference, touching, limit=10.0)
    assert chatters(touched) and touched.saturated_share == 1.0 / np.count_nonzero(time >= 2.0 - 1e-12)
    assert touched.steady_peak_vin == 10.0 and touched.limit == 10.0
    with pytest.raises(ValueError, match="chatter needs the valve's limit"):
        chatters(tracking_metrics(time, reference, reference, touching))


def test_the_streamed_valve_metrics_are_the_array_form_s():
    import numpy as np

    time = np.arange(0.0, 4.0, 1e-3)
    rng = np.random.default_rng(1)
    reference, force = 1200.0 + 0.0 * time, 1200.0 + rng.standard_normal(time.size)
    v_in = np.clip(4.0 * rng.standard_normal(time.size), -10.0, 10.0)
    sink = MetricsSink(reference="r", force="f", voltage="v", limit=10.0)
    sink.open(["time", "r", "f", "v"])
    rows = np.column_stack([time, reference, force, v_in])
    for block in np.array_split(rows, 7):
        sink.consume(None, block)
    streamed, direct = sink.metrics, tracking_metrics(time, reference, force, v_in, limit=10.0)
    assert streamed.saturated_share == direct.saturated_share > 0.0
    assert streamed.steady_peak_vin == direct.steady_peak_vin == 10.0
    assert streamed.total_variation_vin == pytest.approx(direct.total_variation_vin, rel=1e-12)


# --- cases and their limits -----------------------------------------------------------------------

def test_the_default_cases_are_the_scenarios_the_realistic_actuator_and_robustness_draws(pi, built):
    from ehsfmu.studies.robustness import PERTURBED
    from ehsfmu.studies.sweep import build_study

    cases = default_cases(pi, draws=3, seed=5)
    assert [c.name for c in cases] == ["fig3", "fig6", "uncertain", "HF fig3", "HF fig6", "draw 0", "draw 1", "draw 2"]
    assert {c.ssp.name for c in cases[3:5]} == {"EHSForceControlHF_PI.ssp"}
    robustness = build_study(built / "ssp" / "native" / "EHSForceControl.ssp", "fig3", monte_carlo=5, seed=5,
                             perturbations=[(f"plant.{name}", 0.2) for name in PERTURBED])
    assert [c.overrides for c in cases[5:]] == robustness.runs[:3]  # ehsfmu robustness's first draws, same seed


def test_a_package_without_its_realistic_twin_is_refused_unless_told(pi, tmp_path):
    alone = tmp_path / "EHSForceControl_PI.ssp"
    alone.write_bytes(pi.read_bytes())
    with pytest.raises(TuningError, match="EHSForceControlHF_PI.ssp does not exist.*--no-hf"):
        default_cases(alone, draws=0)
    assert [c.name for c in default_cases(alone, draws=0, hf=False)] == ["fig3", "fig6", "uncertain"]
    assert [c.ssp for c in default_cases(alone, draws=0, hf=pi)][3:] == [pi, pi]


def test_the_reference_s_need_is_the_inversion_s_variation(pi):
    fig3 = Case("fig3", pi, "fig3")
    assert reference_need(fig3, step=1e-4) == pytest.approx(18.46, abs=0.01)  # robustness.md's 18.46 V
    (draw,) = draw_cases(pi, 1, seed=0)
    assert reference_need(draw, step=1e-4) != reference_need(fig3, step=1e-4)  # the drawn actuator's need


def test_the_hold_out_is_the_robustness_draws_after_the_tuning_ones(pi):
    tuning, holdout = draw_cases(pi, 3, seed=4), holdout_cases(pi, 2, seed=4, after=3)
    assert [c.name for c in holdout] == ["hold-out 0", "hold-out 1"]
    assert [c.overrides for c in tuning + holdout] == [c.overrides for c in draw_cases(pi, 5, seed=4)]
    assert len(holdout_cases(pi, seed=4)) == 16 and holdout_cases(pi, 1, seed=4)[0].overrides == \
        draw_cases(pi, DEFAULT_DRAWS + 1, seed=4)[-1].overrides
    with pytest.raises(TuningError, match="--holdout -1: allowed range >= 0"):
        holdout_cases(pi, -1)


def test_a_sensor_condition_gives_every_case_its_settings_and_a_noise_seed_of_its_own(pi):
    from ehsfmu.studies.sensors import sensor_condition

    cases = default_cases(pi, draws=2, seed=3, sensor="rig")
    holdout = holdout_cases(pi, 2, seed=3, after=2, sensor="rig")
    expected = sensor_condition("rig").settings(tell_controller=False)
    for case in cases + holdout:
        assert {k: v for k, v in case.overrides.items() if k in expected} == expected
        assert "controller.sensor_noise" not in case.overrides  # the PI is not told: it has no such parameter
    seeds = [case.overrides["sensor.seed"] for case in cases + holdout]
    assert len(set(seeds)) == len(seeds) and seeds[0] == noise_seed(0, 3)
    assert [c.overrides["plant.ks"] for c in cases[5:]] == [c.overrides["plant.ks"] for c in draw_cases(pi, 2, 3)]
    assert with_sensor(cases, None) == cases
    with pytest.raises(TuningError, match="--sensor nope: unknown sensor condition 'nope': known are ideal, "):
        default_cases(pi, draws=0, sensor="nope")


def test_the_ideal_sensor_is_the_package_as_it_is_and_a_noisy_one_degrades_the_true_force(pi):
    point = {"controller.Kp": 0.4, "controller.Ki": 80.0}
    cases = [Case("fig3", pi, "fig3")]
    plain, ideal, noisy = (evaluate(with_sensor(cases, sensor), point, steps=(STEP,), stop=STOP)
                           for sensor in (None, "ideal", "noisy"))
    assert ideal.results[0].max_error == plain.results[0].max_error  # bit for bit
    assert noisy.worst > 3.0 * plain.worst and noisy.feasible  # the true force's error, not the reading's
    assert noisy.results[0].total_variation_vin > 10.0 * plain.results[0].total_variation_vin  # the travel's noise


# --- the search -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def few_cases(pi):
    return [Case("fig3", pi, "fig3"), *draw_cases(pi, 1, seed=0)]


def test_the_same_seed_gives_the_same_best(few_cases):
    first, again, other = (_small_tune(few_cases, seed, trials=20) for seed in (3, 3, 4))
    assert first.feasible and first.trials <= 20
    assert first.best == again.best and first.evaluation.worst == again.evaluation.worst
    assert other.best != first.best


def test_screening_on_the_binding_cases_gives_the_search_that_runs_every_case(pi):
    cases = [Case("fig3", pi, "fig3"), Case("fig6", pi, "fig6"), *draw_cases(pi, 4, seed=0)]
    screened, full = (tune(cases, GAINS, steps=(STEP,), seed=2, trials=24, stop=STOP, screen=screen)
                      for screen in (True, False))
    assert screened.best == full.best and screened.evaluation.results == full.evaluation.results


@pytest.mark.parametrize("workers", [1, 2])
def test_the_early_stop_gives_the_same_search_in_fewer_runs(pi, workers):
    cases = [Case("fig3", pi, "fig3"), Case("fig6", pi, "fig6"), *draw_cases(pi, 4, seed=0)]
    stopped, full = (tune(cases, GAINS, steps=(STEP,), seed=2, trials=48, stop=STOP, workers=workers,
                          early_stop=early_stop) for early_stop in (True, False))
    assert stopped.best == full.best and stopped.evaluation.results == full.evaluation.results
    assert stopped.trials == full.trials
    # one worker: every run after the stop is skipped; two: only those not yet handed to a worker (of 4 per point
    # here, with 2 running and 1 queued, none), so fewer or as many
    assert stopped.runs < full.runs if workers == 1 else stopped.runs <= full.runs, (stopped.runs, full.runs)


def _stiff_holdout(pi):
    """A hold-out plant with twenty times the valve's flow gain: the gains the search favours chatter there."""
    return [Case("hold-out K", pi, "fig3", {"plant.K": 20 * 3.7e-6})]


def test_a_best_point_that_breaks_the_hold_out_is_not_returned(few_cases, pi):
    plain = _small_tune(few_cases, 0, trials=20)
    assert plain.feasible and not evaluate(_stiff_holdout(pi), plain.best, steps=(STEP,), stop=STOP).feasible
    held = tune(few_cases, GAINS, steps=(STEP,), seed=0, trials=20, stop=STOP, holdout=_stiff_holdout(pi),
                holdout_candidates=12)
    assert held.feasible and held.holdout.feasible and held.evaluation.feasible and held.best != plain.best
    assert held.evaluation.worst > plain.evaluation.worst  # the next best that holds
    assert held.line().endswith("; hold-out: 1 cases, worst max |e| "
                                f"{held.holdout.worst:.6g} N, every constraint met)")
    none = tune(few_cases, GAINS, steps=(STEP,), seed=0, trials=20, stop=STOP, holdout=_stiff_holdout(pi),
                holdout_candidates=2)
    assert not none.feasible and none.evaluation.feasible and not none.holdout.feasible
    assert none.infeasible_message().startswith("infeasible on the hold-out: none of the best points of 12 trials")
    assert "hold-out K at h = 0.001 s chatters" in none.infeasible_message()


def _without_fmu_resources(entries):
    """sys.path without the folders of pythonfmu FMUs other tests loaded here: dask's spawned workers inherit
    sys.path and would import the FMU's copy of ehsfmu instead of the installed one (as in test_sweep)."""
    import ehsfmu

    package_root = Path(ehsfmu.__file__).resolve().parents[1]
    return [e for e in entries if not (Path(e or ".") / "ehsfmu").is_dir() or Path(e or ".").resolve() == package_root]


def test_a_dask_cluster_gives_the_local_best(few_cases, monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(sys, "path", _without_fmu_resources(sys.path))
    local = tune(few_cases, GAINS, steps=(STEP,), seed=1, trials=10, stop=STOP, workers=2)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = tune(few_cases, GAINS, steps=(STEP,), seed=1, trials=10, stop=STOP, scheduler=client)
    assert remote.best == local.best and remote.evaluation.results == local.evaluation.results


@pytest.mark.parametrize("energies, expected", [
    ([1.0, 1.001, 0.999], True), ([1.0, 2.0, 3.0], False),  # feasible: scipy's test on the energies
    ([INFEASIBLE + 5.0, INFEASIBLE + 9.0, INFEASIBLE + 2.0], False),  # scipy's would say converged
    ([INFEASIBLE + 5.0, INFEASIBLE + 5.0, INFEASIBLE + 5.0], False),
    ([1.0, 1.0, INFEASIBLE + 1.0], False),  # an infeasible member: not yet
])
def test_convergence_is_judged_on_what_the_energies_measure(energies, expected):
    import numpy as np

    assert converged(np.array(energies)) is expected


def test_a_search_where_nothing_is_feasible_goes_on_past_one_generation(few_cases):
    """The penalty of 1e9 hid the violations' spread from scipy's relative test: one generation, then a stop.
    Now the whole budget goes into the search for a feasible point."""
    wild = [Bound("controller.Kp", 3.0, 5.0), Bound("controller.Ki", 100.0, 300.0)]
    popsize, generations = _population(60, len(wild))
    members = max(5, popsize * len(wild))
    result = _small_tune(few_cases, 0, wild, trials=60)
    assert not result.feasible and generations >= 2
    assert result.trials == members * (generations + 1) > 2 * members, (result.trials, members)


def test_a_range_where_every_point_chatters_is_reported_infeasible(few_cases, pi, tmp_path):
    wild = [Bound("controller.Kp", 3.0, 5.0), Bound("controller.Ki", 100.0, 300.0)]
    result = _small_tune(few_cases, 0, wild, trials=6)
    assert not result.feasible
    assert all(not r.feasible and "chatters" in " ".join(r.violations) for r in result.evaluation.results)
    run = _cli("tune", pi, "--param", "controller.Kp=3:5", "--param", "controller.Ki=100:300", "--no-hf",
               "--draws", "1", "--step", STEP, "--stop", STOP, "--trials", 6, "--workers", 1,
               "--output", tmp_path / "never.ssv")
    assert run.returncode == 1 and run.stderr.count("\n") == 1, run.stderr
    assert "infeasible: no point of 6 trials meets the constraints" in run.stderr and "chatters" in run.stderr
    assert not (tmp_path / "never.ssv").exists() and "best:" not in run.stdout


@pytest.mark.parametrize("arguments, message", [
    (["--param", "controller.Kp"], "expected COMPONENT.NAME=LOW:HIGH"),
    (["--param", "controller.Kp=1:0"], "finite LOW < HIGH"),
    (["--param", "controller.nope=0:1"], "controller has no parameter or input 'nope'"),
    (["--param", "controller.saturate_output=0:1"], "controller.saturate_output = '0.0': allowed true or false"),
    (["--param", "controller.Kp=0:1", "--param", "controller.Kp=1:2"], "given twice"),
    (["--param", "controller.Kp=0:1", "--trials", "3"], "--trials 3: allowed >= 5"),
    (["--param", "controller.Kp=0:1", "--output", "tuned.csv"], "ending in .ssv"),
    (["--param", "controller.Kp=0:1", "--set", "plant.nope=1"], "plant has no parameter or input 'nope'"),
    (["--param", "controller.Kp=0:1", "--stop", "1.5"], "must end after the window"),
    ([], "nothing to tune"),
])
def test_bad_tune_arguments_are_one_line_and_exit_2(pi, capsys, arguments, message):
    assert main(["tune", str(pi), "--draws", "1", "--workers", "1", *arguments]) == 2
    error = capsys.readouterr().err
    assert error.startswith("ehsfmu tune: error:") and error.count("\n") == 1 and message in error, error


# --- the printed result, pasted -------------------------------------------------------------------

@pytest.fixture(scope="module")
def tuned(pi, tmp_path_factory):
    """``ehsfmu tune`` on the default cases (one draw) on two workers: its output and the SSV it wrote."""
    ssv = tmp_path_factory.mktemp("tune") / "tuned.ssv"
    run = _cli("tune", pi, "--param", "controller.Kp=0.05:1", "--param", "controller.Ki=1:200", "--draws", 1,
               "--step", STEP, "--stop", STOP, "--trials", 10, "--workers", 2, "--output", ssv)
    assert run.returncode == 0, run.stderr
    assert "the hold-out (never tuned on), at the reported point:" in run.stdout
    assert sum(line.startswith("| hold-out ") for line in run.stdout.splitlines()) == 16
    last = run.stdout.splitlines()[-1]
    match = re.fullmatch(r"best: (?P<sets>.*) \(worst max \|e\| (?P<worst>\S+) N over 6 cases at h = 0.001 s; "
                         r"hold-out: 16 cases, worst max \|e\| \S+ N, every constraint met\)", last)
    assert match, last
    return match["sets"].split(), float(match["worst"]), ssv


def _printed_max_error(capsys, arguments) -> float:
    assert main(arguments) == 0
    out = capsys.readouterr().out
    return float(re.search(r"max \|e\| after 2 s = (\S+) N", out)[1])


def test_the_pasted_line_applied_by_the_api_and_simulate_gives_the_printed_worst_case(pi, tuned, capsys):
    sets, worst, _ = tuned
    values = dict(item.split("=", 1) for item in sets[1::2])
    assert sets[::2] == ["--set"] * len(values) and set(values) == {"controller.Kp", "controller.Ki"}
    cases = default_cases(pi, draws=1, seed=0)
    evaluation = evaluate(cases, {k: float(v) for k, v in values.items()}, steps=(STEP,), stop=STOP)
    assert evaluation.feasible and float(f"{evaluation.worst:.6g}") == worst
    printed = [_printed_max_error(capsys, [*case.simulate_arguments(), *sets, "--step", str(STEP), "--stop", str(STOP)])
               for case in cases]
    assert max(printed) == float(f"{evaluation.worst:.4g}")  # simulate prints 4 significant digits


def test_the_ssv_loaded_by_simulate_parameters_gives_the_same_numbers(pi, tuned, capsys):
    from ehsfmu.cosim.ssp import read_parameter_file

    sets, _, ssv = tuned
    assert read_parameter_file(ssv) == dict(item.split("=", 1) for item in sets[1::2])
    common = ["simulate", str(pi), "--scenario", "fig6", "--step", str(STEP), "--stop", str(STOP)]
    assert main([*common, *sets]) == 0
    pasted = capsys.readouterr().out
    assert main([*common, "--parameters", str(ssv)]) == 0
    assert capsys.readouterr().out == pasted
    assert main([*common, "--parameters", str(ssv), "--set", "controller.Kp=0.1"]) == 0  # --set comes after
    assert capsys.readouterr().out != pasted


@pytest.mark.parametrize("content, message", [
    (None, "no such parameter set file"),
    ("not xml", "not XML"),
    ('<?xml version="1.0"?><a/>', "its root is not an ssv:ParameterSet"),
    ('<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" '
     'name="x"><ssv:Parameters><ssv:Parameter name="Kp"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters>'
     '</ssv:ParameterSet>', "parameter 'Kp' is not named component.variable"),
])
@pytest.mark.parametrize("command", ["simulate", "compare", "sweep"])
def test_a_bad_parameter_file_is_one_line_and_exit_2(pi, tmp_path, capsys, command, content, message):
    path = tmp_path / "set.ssv"
    if content is not None:
        path.write_text(content)
    extra = ["--output", str(tmp_path / "sweep.csv")] if command == "sweep" else []
    assert main([command, str(pi), "--parameters", str(path), *extra]) == 2  # before any run
    error = capsys.readouterr().err
    assert error.startswith(f"ehsfmu {command}: error: --parameters") and error.count("\n") == 1
    assert message in error, error
