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
from ehsfmu.studies.tuning import (CHATTER_FACTOR, INFEASIBLE, Bound, Case, TuningError, _population, chatter_limit,
                                   converged, default_cases, draw_cases, evaluate, parse_bound, reference_need, tune)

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


def test_the_chatter_limit_is_one_and_a_half_times_the_inversion_s_variation(pi):
    fig3 = Case("fig3", pi, "fig3")
    assert reference_need(fig3, step=1e-4) == pytest.approx(18.46, abs=0.01)  # robustness.md's 18.46 V
    assert chatter_limit(fig3, step=1e-4) == CHATTER_FACTOR * reference_need(fig3, step=1e-4)
    (draw,) = draw_cases(pi, 1, seed=0)
    assert reference_need(draw, step=1e-4) != reference_need(fig3, step=1e-4)  # the drawn actuator's need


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
    (["--param", "controller.saturate_output=0:1"], "only Real ones are tuned"),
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
    last = run.stdout.splitlines()[-1]
    match = re.fullmatch(r"best: (?P<sets>.*) \(worst max \|e\| (?P<worst>\S+) N over 6 cases at h = 0.001 s\)", last)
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
