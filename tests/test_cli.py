"""The command line as a new user meets it: metrics window, failing rows, output names, bad numbers, folders."""
from __future__ import annotations

import csv
import re
import subprocess
import sys

import numpy as np
import pytest

from ehsfmu.cli import main
from ehsfmu.cosim.master import simulate_ssp
from ehsfmu.studies.metrics import tracking_metrics

METRICS = re.compile(r"^max \|e\| after (?P<window>\S+) s = (?P<max>\S+) N, RMS e = (?P<rms>\S+) N, "
                     r"peak \|Vin\| = (?P<peak>\S+) V, TV\(Vin\) after \S+ s = (?P<tv>\S+) V "
                     r"\(window (?P<start>\S+) to (?P<end>\S+) s, (?P<samples>\d+) samples\)$", re.M)


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "ehsfmu.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def _one_error_line(run, status):
    assert run.returncode == status, run.stdout + run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    return lines[0]


# --- simulate: the metrics window -----------------------------------------------------------------

@pytest.mark.fmu
@pytest.mark.parametrize("stop", [1.5, 2.0])
def test_simulate_that_ends_before_two_samples_of_the_window_says_so(native_ssp, stop):
    run = _cli("simulate", native_ssp, "--stop", stop)
    assert run.returncode == 0, run.stderr
    assert not METRICS.search(run.stdout)
    samples = 0 if stop < 2.0 else 1
    assert (f"no steady-state metrics: the run ends at {stop:g} s and the steady window starts at 2 s "
            f"({samples} sample") in run.stdout


@pytest.mark.fmu
@pytest.mark.parametrize("window", [None, 1.0])
def test_simulate_prints_its_window_and_the_metrics_of_it(native_ssp, window):
    extra = () if window is None else ("--window", window)
    run = _cli("simulate", native_ssp, "--stop", 2.5, *extra)
    assert run.returncode == 0, run.stderr
    found = METRICS.search(run.stdout)
    assert found, run.stdout
    start = 2.0 if window is None else window
    result = simulate_ssp(native_ssp, stop=2.5)
    expected = tracking_metrics(result["time"], result["reference.F_ref"], result["plant.F"],
                                result["controller.Vin"], window=start)
    assert float(found["window"]) == float(found["start"]) == start and float(found["end"]) == 2.5
    assert int(found["samples"]) == np.count_nonzero(result["time"] >= start - 1e-12)
    assert float(found["max"]) == pytest.approx(expected.max_error, rel=1e-3)
    assert float(found["rms"]) == pytest.approx(expected.rms_error, rel=1e-3)
    assert float(found["tv"]) == pytest.approx(expected.total_variation_vin, rel=1e-3)


# --- output names checked before anything runs ------------------------------------------------------

@pytest.mark.parametrize("option, name, message", [
    ("--plot", "out.txt", "--plot {path}: unknown suffix '.txt'; name it ending in .png, .pdf or .svg (PNG, PDF, SVG)"),
    ("--plot", "out", "--plot {path}: no suffix; name it ending in .png, .pdf or .svg (PNG, PDF, SVG)"),
    ("--output", "run.xlsx", "--output {path}: unknown suffix '.xlsx'; name it ending in .csv or .parquet "
                             "(CSV, Parquet)"),
])
def test_an_output_name_without_a_format_is_refused_before_the_run(tmp_path, option, name, message):
    # the package does not exist: had anything been opened or run, the error would be about it
    path = tmp_path / name
    line = _one_error_line(_cli("simulate", tmp_path / "none.ssp", option, path), 2)
    assert line == f"ehsfmu simulate: error: {message.format(path=path)}"
    assert not path.exists()


@pytest.mark.fmu
def test_a_bad_plot_name_leaves_no_file_and_runs_nothing(native_ssp, tmp_path):
    target = tmp_path / "out.txt"
    run = _cli("simulate", native_ssp, "--plot", target)
    _one_error_line(run, 2)
    assert run.stdout == "" and not target.exists()


def test_an_output_folder_is_refused(tmp_path):
    line = _one_error_line(_cli("simulate", tmp_path / "none.ssp", "--output", tmp_path), 2)
    assert line.endswith(f"--output {tmp_path}: is a folder; name a file ending in .csv or .parquet")


def test_parquet_without_pyarrow_is_refused_before_the_package_is_opened(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # as on a machine without the parquet extra
    target = tmp_path / "run.parquet"
    assert main(["simulate", str(tmp_path / "none.ssp"), "--output", str(target)]) == 1
    error = capsys.readouterr().err
    assert error == ("ehsfmu simulate: error: run.parquet: Parquet output needs pyarrow "
                     "(pip install 'ehsfmu[parquet]')\n")
    assert not target.exists()


# --- numbers with a minus ----------------------------------------------------------------------------

@pytest.mark.parametrize("option, value", [("--step", "-1e-4"), ("--stop", "-2"), ("--step", "-.5"),
                                           ("--output-interval", "-1E-3"), ("--window", "-inf")])
def test_a_negative_number_reaches_the_options_own_check(tmp_path, option, value):
    line = _one_error_line(_cli("simulate", tmp_path / "none.ssp", option, value), 2)
    assert line == f"ehsfmu simulate: error: argument {option}: '{value}' is invalid: allowed range > 0, finite"


def test_a_negative_number_for_compare_too(tmp_path):
    line = _one_error_line(_cli("compare", tmp_path / "a.ssp", "--step", "-1e-4"), 2)
    assert "argument --step: '-1e-4' is invalid: allowed range > 0, finite" in line


def test_an_option_still_needs_its_value():
    line = _one_error_line(_cli("simulate", "x.ssp", "--step"), 2)
    assert "argument --step: expected one argument" in line


# --- a folder given as the package ----------------------------------------------------------------------

@pytest.mark.fmu
def test_a_folder_given_as_the_package_says_it_is_a_folder(native_ssp):
    folder = native_ssp.parent
    line = _one_error_line(_cli("simulate", folder, "--stop", "0.01"), 1)
    assert line.startswith(f"ehsfmu simulate: error: {folder}: is a folder, not an SSP package (a .ssp file); "
                           "it holds EHSForceControl.ssp, ")
    line = _one_error_line(_cli("convergence", folder, "--steps", "1e-3"), 1)
    assert f"{folder}: is a folder, not an SSP package" in line


def test_an_empty_folder_lists_nothing(tmp_path):
    line = _one_error_line(_cli("simulate", tmp_path), 1)
    assert line == f"ehsfmu simulate: error: {tmp_path}: is a folder, not an SSP package (a .ssp file)"


# --- compare: a row per package, failed ones included ----------------------------------------------------

@pytest.mark.fmu
def test_compare_with_a_missing_package_and_a_folder_gives_their_rows_and_the_others(native_ssp, tmp_path):
    pi = native_ssp.with_name("EHSForceControl_PI.ssp")
    missing = tmp_path / "missing.ssp"
    table = tmp_path / "table.csv"
    run = _cli("compare", native_ssp, missing, native_ssp.parent, pi, "--stop", "2.5", "--output", table)
    assert run.returncode == 1
    lines = [ln for ln in run.stdout.splitlines() if ln.startswith("| ") and "---" not in ln][1:]
    assert [ln.split("|")[1].strip() for ln in lines] == [native_ssp.name, "missing.ssp", native_ssp.parent.name,
                                                         pi.name]
    assert f"failed: {missing}: no such SSP file" in lines[1]
    assert "is a folder, not an SSP package" in lines[2]
    assert "failed" not in lines[0] and "failed" not in lines[3]
    assert run.stderr.strip().splitlines()[-1] == (f"ehsfmu compare: 2 of 4 systems failed: missing.ssp, "
                                                    f"{native_ssp.parent.name} (their rows give the reason)")
    with open(table) as handle:
        rows = list(csv.DictReader(handle))
    result = simulate_ssp(pi, stop=2.5)
    expected = tracking_metrics(result["time"], result["reference.F_ref"], result["plant.F"],
                                result["controller.Vin"])
    assert float(rows[3]["max_error"]) == expected.max_error and rows[3]["error"] == ""
    assert rows[1]["max_error"] == "" and "no such SSP file" in rows[1]["error"]


def test_compare_with_every_package_missing_fails_every_row(tmp_path):
    run = _cli("compare", tmp_path / "a.ssp", tmp_path / "b.ssp")
    assert run.returncode == 1
    assert run.stdout.count("no such SSP file") == 2
    assert run.stderr.strip().splitlines()[-1].startswith("ehsfmu compare: 2 of 2 systems failed")


# --- convergence names the scenario it ran ----------------------------------------------------------------

@pytest.mark.fmu
def test_convergence_without_scenario_is_labelled_with_the_packages_own(native_ssp, tmp_path):
    run = _cli("convergence", native_ssp, "--steps", "5e-4", "--stop", "2.2", "--workers", "1", "--outdir", tmp_path)
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["convergence_fig3.md", "convergence_fig3.png"]
    assert (tmp_path / "convergence_fig3.md").read_text().startswith(
        f"Convergence of {native_ssp.name}, scenario fig3, 2.2 s")
