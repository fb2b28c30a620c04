"""Parameter studies: study construction (tier 1), runs on a process pool and a dask cluster (tier 3)."""
from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ehsfmu.cosim.master import simulate_ssp
from ehsfmu.studies.metrics import tracking_metrics
from ehsfmu.studies.sweep import METRIC_COLUMNS, build_study, parse_grid, parse_perturbation, run_study

STOP = 2.1


def test_grid_and_perturbation_parsing():
    assert parse_grid("controller.eps=0.005, 0.01") == ("controller.eps", [0.005, 0.01])
    assert parse_perturbation("plant.ks=20%") == ("plant.ks", pytest.approx(0.2))
    assert parse_perturbation("plant.m=0.3") == ("plant.m", 0.3)
    # text that is no number stays text: the variable's FMI type decides in build_study
    assert parse_grid("controller.saturate_output=true, false") == ("controller.saturate_output", ["true", "false"])
    for bad, message in (("eps=1,2", "expected component.param"), ("controller.eps=nan", "not finite")):
        with pytest.raises(ValueError, match=message):
            parse_grid(bad)
    with pytest.raises(ValueError, match="allowed range 0 < p < 100 %"):
        parse_perturbation("plant.ks=150%")


def _rows_equal(first, second):
    assert len(first) == len(second)
    for a, b in zip(first, second):
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], float) and math.isnan(a[key]):
                assert isinstance(b[key], float) and math.isnan(b[key]), key
            else:
                assert a[key] == b[key], key


@pytest.mark.fmu
def test_a_grid_is_the_product_of_its_values(ssp):
    study = build_study(ssp, "fig3", [parse_grid("controller.eps=0.005,0.01,0.02"), parse_grid("controller.a=5,10")])
    assert len(study.runs) == 6 and study.parameters == ["controller.eps", "controller.a"]
    assert study.runs[1] == {"controller.eps": 0.005, "controller.a": 10.0}


@pytest.mark.fmu
def test_monte_carlo_draws_are_reproducible_and_within_the_band(ssp):
    perturb = [parse_perturbation("plant.ks=20%"), parse_perturbation("plant.beta_e=30%")]
    first = build_study(ssp, "fig3", [], 50, perturb, seed=7)
    again = build_study(ssp, "fig3", [], 50, perturb, seed=7)
    other = build_study(ssp, "fig3", [], 50, perturb, seed=8)
    assert first.runs == again.runs != other.runs
    ks = np.array([r["plant.ks"] for r in first.runs])
    assert np.all((0.8 * 1.206e5 <= ks) & (ks <= 1.2 * 1.206e5)) and ks.std() > 0.05 * 1.206e5
    with pytest.raises(ValueError, match="--perturb plant.kss: plant has no parameter or input 'kss'"):
        build_study(ssp, "fig3", [], 2, [parse_perturbation("plant.kss=20%")])


@pytest.fixture(scope="module")
def pool_rows(native_ssp):
    study = build_study(native_ssp, "fig3", [parse_grid("controller.eps=0.01,-1"), parse_grid("controller.Gamma=300,1000")],
                        stop=STOP)
    return study, run_study(study, workers=2)


@pytest.mark.fmu
def test_the_pool_runs_every_run_and_a_failed_run_is_a_row(ssp, pool_rows):
    study, rows = pool_rows
    assert [r["run"] for r in rows] == [0, 1, 2, 3]
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "failed"], [r["error"] for r in rows]
    assert "eps = -1.0 is invalid" in rows[2]["error"] and all(math.isnan(rows[2][c]) for c in METRIC_COLUMNS)
    direct = simulate_ssp(ssp, "fig3", parameters=study.runs[1], stop=STOP)
    metrics = tracking_metrics(direct["time"], direct["reference.F_ref"], direct["plant.F"], direct["controller.Vin"])
    assert rows[1]["max_error"] == metrics.max_error and rows[1]["peak_vin"] == metrics.peak_vin


def _without_fmu_resources(entries):
    """sys.path without the folders of FMUs that other tests loaded in this process.

    pythonfmu prepends an FMU's resources (which hold its copy of ehsfmu) to sys.path when an
    importer other than the project's master instantiates it; dask's spawned workers inherit
    sys.path and would import that copy instead of the installed package.
    """
    import ehsfmu

    package_root = Path(ehsfmu.__file__).resolve().parents[1]
    return [e for e in entries if not (Path(e or ".") / "ehsfmu").is_dir() or Path(e or ".").resolve() == package_root]


@pytest.mark.fmu
def test_a_dask_local_cluster_gives_the_pool_s_table(pool_rows, monkeypatch):
    distributed = pytest.importorskip("distributed")
    study, rows = pool_rows
    monkeypatch.setattr(sys, "path", _without_fmu_resources(sys.path))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 2
            on_dask = run_study(study, scheduler=client)
    _rows_equal(on_dask, rows)


def _cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "ehsfmu.cli", *map(str, args)], capture_output=True, text=True,
                          **kwargs)


@pytest.mark.fmu
def test_cli_monte_carlo_writes_the_table_and_the_histograms(native_ssp, tmp_path):
    table, plot = tmp_path / "mc.csv", tmp_path / "mc.png"
    run = _cli("sweep", native_ssp, "--scenario", "fig3", "--monte-carlo", "3", "--perturb", "plant.ks=20%",
               "--seed", "3", "--stop", STOP, "--workers", "2", "--output", table, "--plot", plot)
    assert run.returncode == 0, run.stderr
    with open(table) as handle:
        rows = list(csv.DictReader(handle))
    assert [r["status"] for r in rows] == ["ok"] * 3
    assert len({r["plant.ks"] for r in rows}) == 3
    assert plot.read_bytes()[:4] == b"\x89PNG"
    assert run.stderr == ""  # the progress bar shows on a terminal only (tests/test_streaming.py)


@pytest.mark.fmu
def test_cli_sweep_bad_arguments_are_one_line(ssp, tmp_path):
    run = _cli("sweep", ssp, "--grid", "controller.eps", "--output", tmp_path / "x.csv")
    assert run.returncode == 2 and run.stderr.strip().count("\n") == 0 and "expected component.param" in run.stderr
    run = _cli("sweep", ssp, "--perturb", "plant.ks=20%", "--output", tmp_path / "x.csv")
    assert run.returncode == 2 and "--perturb needs --monte-carlo" in run.stderr


@pytest.mark.fmu
def test_ctrl_c_stops_the_sweep_and_keeps_the_finished_rows(native_ssp, tmp_path):
    """On a terminal (a pseudo-terminal here) the progress bar counts the runs; Ctrl-C after the first
    keeps the finished rows."""
    from interrupted import interrupted_sweep

    table = tmp_path / "partial.csv"
    returncode, seen = interrupted_sweep(native_ssp, table)
    assert returncode == 130, seen
    assert "sweep" in seen and "run" in seen  # tqdm's bar: description and unit
    assert "interrupted" in seen
    with open(table) as handle:
        rows = list(csv.DictReader(handle))
    assert 1 <= len(rows) < 8 and all(r["status"] == "ok" for r in rows)


# --- values of the variable's FMI type, fixed parameters, errors before any run ---------------------

def _direct_metrics(ssp, parameters, stop=STOP):
    direct = simulate_ssp(ssp, "fig3", parameters=parameters, stop=stop)
    return tracking_metrics(direct["time"], direct["reference.F_ref"], direct["plant.F"], direct["controller.Vin"])


@pytest.mark.fmu
def test_build_study_gives_grid_values_their_fmi_type(native_ssp):
    study = build_study(native_ssp, "fig3", [parse_grid("controller.disturbance_rejection=0,1,2"),
                                             parse_grid("controller.saturate_output=false,true")],
                        fixed={"controller.Vmax": "8", "controller.sampling_compensation": "1"})
    assert study.fixed == {"controller.Vmax": 8.0, "controller.sampling_compensation": True}
    assert type(study.fixed["controller.Vmax"]) is float
    values = [(r["controller.disturbance_rejection"], r["controller.saturate_output"]) for r in study.runs]
    assert values == [(0, False), (0, True), (1, False), (1, True), (2, False), (2, True)]
    assert all(type(a) is int and type(b) is bool for a, b in values)
    assert study.parameters == ["controller.Vmax", "controller.sampling_compensation",
                                "controller.disturbance_rejection", "controller.saturate_output"]


@pytest.mark.fmu
@pytest.mark.parametrize("grid, perturb, message", [
    (["controller.Gama=1,2"], [], "--grid controller.Gama: controller has no parameter or input 'Gama'"),
    (["valve.eps=1,2"], [], "no component 'valve'"),
    (["controller.disturbance_rejection=0,1.5"], [], "disturbance_rejection = 1.5 is not a valid Integer"),
    (["controller.saturate_output=true,maybe"], [], "saturate_output = 'maybe' is not a valid Boolean"),
    (["controller.eps=0.01,a"], [], "eps = 'a' is not a valid Real"),
    ([], ["controller.disturbance_rejection=10%"], "an Integer parameter; only Real ones can be perturbed"),
])
def test_build_study_refuses_names_and_values_no_fmu_has(native_ssp, grid, perturb, message):
    from ehsfmu.cosim.master import ParameterError

    with pytest.raises(ParameterError, match=message):
        build_study(native_ssp, "fig3", [parse_grid(g) for g in grid], 2 if perturb else 0,
                    [parse_perturbation(p) for p in perturb])


@pytest.mark.fmu
def test_cli_grid_of_an_integer_parameter_runs_every_variant(native_ssp, tmp_path):
    table = tmp_path / "variants.csv"
    run = _cli("sweep", native_ssp, "--scenario", "fig3", "--grid", "controller.disturbance_rejection=0,1,2",
               "--set", "controller.saturate_output=true", "--stop", STOP, "--workers", "2", "--output", table)
    assert run.returncode == 0, run.stderr
    with open(table) as handle:
        rows = list(csv.DictReader(handle))
    assert [r["status"] for r in rows] == ["ok"] * 3, [r["error"] for r in rows]
    assert [r["controller.disturbance_rejection"] for r in rows] == ["0", "1", "2"]
    assert [r["controller.saturate_output"] for r in rows] == ["True"] * 3
    for variant, row in enumerate(rows):
        metrics = _direct_metrics(native_ssp, {"controller.disturbance_rejection": variant,
                                               "controller.saturate_output": True})
        assert float(row["max_error"]) == metrics.max_error and float(row["peak_vin"]) == metrics.peak_vin


@pytest.mark.fmu
@pytest.mark.parametrize("arguments, message", [
    (["--grid", "controller.Gama=1,2"], "controller has no parameter or input 'Gama'"),
    (["--grid", "controller.disturbance_rejection=1.5"], "is not a valid Integer"),
    (["--set", "controller.saturate_output=maybe"], "is not a valid Boolean"),
    (["--set", "plant.kss=1", "--grid", "controller.eps=0.01"], "plant has no parameter or input 'kss'"),
])
def test_cli_sweep_refuses_a_name_or_value_before_any_run(native_ssp, tmp_path, arguments, message):
    table = tmp_path / "never.csv"
    run = _cli("sweep", native_ssp, *arguments, "--stop", STOP, "--workers", "1", "--output", table)
    assert run.returncode == 2, run.stderr
    assert run.stderr.strip().count("\n") == 0 and message in run.stderr and "Traceback" not in run.stderr
    assert run.stdout == "" and not table.exists()


@pytest.mark.fmu
def test_cli_sweep_whose_every_run_failed_exits_non_zero(native_ssp, tmp_path):
    table = tmp_path / "failed.csv"
    run = _cli("sweep", native_ssp, "--grid", "controller.eps=-1,-2", "--stop", STOP, "--workers", "1",
               "--output", table)
    assert run.returncode == 1
    assert "every run failed" in run.stderr and "eps = -1.0 is invalid" in run.stderr
    with open(table) as handle:
        assert [r["status"] for r in csv.DictReader(handle)] == ["failed", "failed"]


@pytest.mark.fmu
def test_runs_of_one_process_share_one_prepared_package(native_ssp):
    from ehsfmu.studies import pool
    from ehsfmu.studies.sweep import run_one

    pool.release_prepared()
    try:
        outcomes = [run_one(str(native_ssp), "fig3", {"controller.eps": eps}, None, STOP) for eps in (0.02, 0.01)]
        outcomes.append(run_one(str(native_ssp), "fig6", {}, None, STOP))
        assert len(pool._PREPARED) == 1
    finally:
        pool.release_prepared()
    assert outcomes[1]["max_error"] == _direct_metrics(native_ssp, {"controller.eps": 0.01}).max_error
    direct = simulate_ssp(native_ssp, "fig6", stop=STOP)
    assert outcomes[2]["max_error"] == tracking_metrics(direct["time"], direct["reference.F_ref"], direct["plant.F"],
                                                        direct["controller.Vin"]).max_error
