"""What a new user met on the command line: each a usage error of one line, or the run the user meant."""
from __future__ import annotations

import csv
import subprocess
import sys

import pytest
from conftest import ROOT


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "ehsfmu.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def _one_error_line(run, status, command):
    assert run.returncode == status, run.stdout + run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    assert lines[0].startswith(f"ehsfmu {command}: error: "), lines[0]
    return lines[0]


# --- no package needed ----------------------------------------------------------------------------

def test_help_has_no_rst_markup_and_lists_app():
    run = _cli("--help")
    assert run.returncode == 0, run.stderr
    assert "``" not in run.stdout
    assert "app" in run.stdout.split("positional arguments")[0]


def test_version_is_the_installed_distributions():
    from importlib.metadata import version

    run = _cli("--version")
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"ehsfmu {version('ehsfmu')}"


@pytest.mark.parametrize("command", [("figures",), ("convergence", "x.ssp")])
def test_workers_zero_is_a_usage_error(command, tmp_path):
    line = _one_error_line(_cli(*command, "--workers", 0, "--outdir", tmp_path), 2, command[0])
    assert "--workers 0: allowed range >= 1" in line


@pytest.mark.parametrize("command", ["simulate", "sweep", "compare"])
def test_a_step_longer_than_the_run_is_refused(command, tmp_path):
    extra = ("--output", tmp_path / "x.csv") if command == "sweep" else ()
    line = _one_error_line(_cli(command, tmp_path / "x.ssp", "--step", 1, "--stop", 0.5, *extra), 2, command)
    assert "--step 1 exceeds --stop 0.5" in line


def test_tune_step_longer_than_the_run_is_refused(tmp_path):
    line = _one_error_line(_cli("tune", tmp_path / "x.ssp", "--param", "controller.eps=0.01:0.1", "--step", 1,
                                "--stop", 0.5), 2, "tune")
    assert "--step 1 exceeds --stop 0.5" in line


# --- with the native package ----------------------------------------------------------------------

@pytest.mark.fmu
def test_sweep_workers_zero_is_a_usage_error(native_ssp, tmp_path):
    line = _one_error_line(_cli("sweep", native_ssp, "--grid", "controller.eps=0.01", "--workers", 0,
                                "--output", tmp_path / "x.csv"), 2, "sweep")
    assert "--workers 0" in line


@pytest.mark.fmu
def test_perturbation_without_percent_says_the_percent_is_missing(native_ssp, tmp_path):
    line = _one_error_line(_cli("sweep", native_ssp, "--monte-carlo", 2, "--perturb", "plant.ks=20",
                                "--output", tmp_path / "x.csv"), 2, "sweep")
    assert "plant.ks=20%" in line and "allowed range 0 < p < 100 %" not in line


@pytest.mark.fmu
def test_app_on_a_folder_says_it_is_a_folder(native_ssp):
    line = _one_error_line(_cli("app", native_ssp.parent), 1, "app")
    assert "is a folder" in line and native_ssp.name in line


@pytest.mark.fmu
@pytest.mark.parametrize("given", [("--grid", "controller.eps=0.01,0.02", "--grid", "controller.eps=0.03"),
                                   ("--set", "controller.eps=0.01", "--grid", "controller.eps=0.03"),
                                   ("--grid", "plant.ks=1e9", "--monte-carlo", 2, "--perturb", "plant.ks=10%")])
def test_sweep_refuses_a_parameter_given_twice(native_ssp, tmp_path, given):
    out = tmp_path / "x.csv"
    line = _one_error_line(_cli("sweep", native_ssp, *given, "--stop", 3, "--output", out), 2, "sweep")
    assert "give each parameter once" in line
    assert not out.exists()


@pytest.mark.fmu
def test_sweep_window_gives_metrics_of_a_short_run_and_one_run_is_singular(native_ssp, tmp_path):
    out = tmp_path / "x.csv"
    run = _cli("sweep", native_ssp, "--grid", "controller.eps=0.01", "--stop", 1.5, "--window", 1,
               "--workers", 1, "--output", out)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("1 run, 0 failed: "), run.stdout
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 1 and rows[0]["status"] == "ok" and float(rows[0]["max_error"]) > 0


@pytest.mark.fmu
def test_sweep_stop_inside_the_window_is_a_usage_error(native_ssp, tmp_path):
    line = _one_error_line(_cli("sweep", native_ssp, "--grid", "controller.eps=0.01", "--stop", 1.5,
                                "--output", tmp_path / "x.csv"), 2, "sweep")
    assert "--window" in line


@pytest.mark.fmu
def test_output_interval_that_does_not_divide_the_run_is_refused(native_ssp, tmp_path):
    out = tmp_path / "x.csv"
    line = _one_error_line(_cli("simulate", native_ssp, "--stop", 1, "--output-interval", 5, "--output", out),
                           2, "simulate")
    assert "--output-interval 5 does not divide the run" in line and "e.g. 1" in line


@pytest.mark.fmu
@pytest.mark.parametrize("command", ["simulate", "sweep", "compare", "convergence", "tune"])
def test_setting_an_input_driven_by_a_connection_is_refused(native_ssp, tmp_path, command):
    extra = {"sweep": ("--output", tmp_path / "x.csv", "--stop", 3), "convergence": ("--outdir", tmp_path),
             "tune": ("--param", "controller.eps=0.005:0.02", "--no-hf", "--stop", 3)}.get(command, ("--stop", 3))
    line = _one_error_line(_cli(command, native_ssp, "--set", "controller.F_meas=3", *extra), 2, command)
    assert "controller.F_meas" in line and "sensor.F_meas" in line


@pytest.mark.fmu
@pytest.mark.parametrize("edition", ["native", "pythonfmu"])
@pytest.mark.parametrize("value", ["1e-300", "5e-05"])
def test_an_eps_the_observer_cannot_resolve_is_refused_with_its_range(native_ssp, ssp, tmp_path, edition, value):
    """An eps below max_step passed the field's range check (> 0) and then failed in doStep with F = nan:
    now the controller's initialization refuses it, naming the variable and its allowed range."""
    package = native_ssp if edition == "native" else ssp
    line = _one_error_line(_cli("simulate", package, "--set", f"controller.eps={value}", "--stop", 0.01,
                                "--output", tmp_path / "x.csv"), 1, "simulate")
    assert f"eps = {value} is invalid: allowed range eps >= max_step = 0.0001 s" in line, line
    assert "nan" not in line


@pytest.mark.fmu
def test_compare_refuses_a_row_override_of_a_connected_input(native_ssp):
    line = _one_error_line(_cli("compare", native_ssp, f"{native_ssp}@controller.F_meas=3", "--stop", 3),
                           2, "compare")
    assert "controller.F_meas" in line and "sensor.F_meas" in line


@pytest.mark.fmu
def test_figures_name_the_plant_failure_behind_a_figure_that_cannot_be_made(native_ssp, tmp_path):
    run = _cli("figures", "--ssp", native_ssp, "--step", 1e-3, "--stop", 2.5, "--outdir", tmp_path,
               "--workers", 2, timeout=900)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    last = run.stderr.strip().splitlines()[-1]
    # the paper's law fails at this step: its figure and its rows of metrics.md are named, not left out silently
    rows = "fig3 co-simulation, fig6 co-simulation, uncertain co-simulation"
    assert last.startswith(f"ehsfmu figures: error: 2 not written (switching, 3 rows of metrics.md ({rows})); "), last
    assert "the run failed at t = 1.702 s" in last and "plant failed in doStep" in last
    page = " ".join((ROOT / "docs" / "command-line.md").read_text().split())
    head, _, cause = last.partition(f"; the others are in {tmp_path}; ")
    assert f"(`{head}; the others are in y; {cause.split(' plant failed in doStep')[0]} plant failed in doStep ...`)" \
        in page
    table = (tmp_path / "metrics.md").read_text()
    assert "Not in the table, their runs failed at this step:" in table
    assert "- fig3 co-simulation: failed at t = 1.702 s: plant failed in doStep" in table


def test_monte_carlo_histogram_says_how_many_runs_never_get_within_one_percent(tmp_path, monkeypatch):
    import math
    from pathlib import Path

    import matplotlib.axes

    from ehsfmu.studies.sweep import Study, plot_study

    titles = []
    shown = matplotlib.axes.Axes.set_title
    monkeypatch.setattr(matplotlib.axes.Axes, "set_title",
                        lambda self, text, *a, **k: (titles.append(text), shown(self, text, *a, **k))[1])
    rows = [{"run": i, "status": "ok", "error": "", "max_error": 1.0 + i, "rms_error": 0.5,
             "time_into_1pct": math.nan if i < 3 else 0.1 * i, "peak_vin": 5.0, "total_variation_vin": 1.0}
            for i in range(10)]
    plot_study(rows, Study(Path("x.ssp"), None, [{}] * 10), tmp_path / "mc.png", monte_carlo=10)
    assert titles == ["3 of 10 runs left out: never within ±1 %"]
    assert (tmp_path / "mc.png").is_file()
