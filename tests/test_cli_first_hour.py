"""The first hour on the command line: every mistake the arguments show is one line and exit status 2, before
any run, with the nearest valid value where there is one; figures and tune say what they leave out."""
from __future__ import annotations

import re
import subprocess
import sys

import pytest


def _cli(*args, timeout=600, cwd=None):
    return subprocess.run([sys.executable, "-m", "ehsfmu.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def _usage_line(run, command):
    assert run.returncode == 2, run.stdout + run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    assert lines[0].startswith(f"ehsfmu {command}: error: "), lines[0]
    return lines[0]


def _command_line_page() -> str:
    from conftest import ROOT

    return " ".join((ROOT / "docs" / "command-line.md").read_text().split())


def _sibling(native_ssp, suffix):
    return native_ssp.with_name(f"EHSForceControl{suffix}.ssp")


# --- simulate and app ---------------------------------------------------------------------------

@pytest.mark.fmu
@pytest.mark.parametrize("given,expected", [
    (("--step", 3e-4, "--stop", 1), ["--step 0.0003", "not a whole number of steps", "e.g. 0.00025 or 0.00032",
                                     "--stop 0.9999"]),
    (("--output-interval", 1.5e-4, "--stop", 1), ["--output-interval 0.00015 is not a whole multiple of the step",
                                                  "e.g. 0.0001 or 0.0002"]),
    (("--scenario", "fig33", "--stop", 1), ["--scenario fig33", "fig3, fig6, saturated, uncertain"]),
    (("--set", "controller.foo=1", "--stop", 1), ["--set controller.foo", "no parameter or input 'foo'"]),
    (("--step", 1e-9, "--stop", 10), ["1e+10 steps", "at most 1e+09", "a step of at least 1e-08 s"]),
])
def test_simulate_usage_mistakes_exit_2_before_the_run(native_ssp, tmp_path, given, expected):
    out = tmp_path / "run.csv"
    line = _usage_line(_cli("simulate", native_ssp, *given, "--output", out), "simulate")
    for text in expected:
        assert text in line, line
    assert not out.exists()


@pytest.mark.fmu
def test_app_port_outside_the_range_is_a_usage_error(native_ssp):
    assert "--port 0: allowed range 1 ... 65535" in _usage_line(_cli("app", native_ssp, "--port", 0), "app")


# --- tune ----------------------------------------------------------------------------------------

@pytest.mark.fmu
@pytest.mark.parametrize("suffix,param,expected", [
    ("_PI", "controller.Kp=-1:3", "controller.Kp = '-1.0' is out of range: allowed >= 0"),
    ("_PI", "controller.Kp=-3:-1", "controller.Kp = '-3.0' is out of range: allowed >= 0"),
    ("", "controller.eps=-0.01:0.05", "controller.eps = '-0.01' is out of range: allowed > 0"),
    ("_Sampled", "controller.sampled_bandwidth=0.1:2", "controller.sampled_bandwidth = '2.0' is out of range: "
                                                       "allowed > 0 and <= 1"),
])
def test_tune_ranges_are_checked_against_the_declared_range_before_any_run(native_ssp, suffix, param, expected):
    run = _cli("tune", _sibling(native_ssp, suffix), "--param", param, "--step", 1e-3, "--draws", 2,
               "--trials", 30)
    line = _usage_line(run, "tune")
    assert expected in line, line
    assert "trials" not in run.stdout


@pytest.mark.fmu
def test_tune_step_that_does_not_divide_the_run_is_a_usage_error(native_ssp):
    line = _usage_line(_cli("tune", _sibling(native_ssp, "_PI"), "--param", "controller.Kp=0.1:1", "--step", 3e-4,
                            "--no-hf", "--draws", 1), "tune")
    assert "--step 0.0003" in line and "e.g. 0.00025 or 0.00032" in line


@pytest.mark.fmu
def test_tune_says_when_a_tuned_value_is_at_the_edge_of_its_range(native_ssp):
    # the tuned Ki is 46-95: a range far below it ends pinned at its top
    run = _cli("tune", _sibling(native_ssp, "_PI"), "--param", "controller.Ki=0.5:2", "--set", "controller.Kp=0.4",
               "--step", 1e-3, "--stop", 3, "--no-hf", "--draws", 0, "--trials", 30, "--workers", 1)
    assert run.returncode == 0, run.stderr
    warnings = [line for line in run.stderr.splitlines() if line.startswith("ehsfmu tune: warning: ")]
    assert len(warnings) == 1, run.stderr
    assert "controller.Ki = " in warnings[0] and "at the top of its range 0.5:2" in warnings[0]
    assert run.stdout.strip().splitlines()[-1].startswith("best: ")
    assert f"(`{warnings[0]}`)" in _command_line_page()  # the page's example is this run's line


# --- convergence, robustness ---------------------------------------------------------------------

@pytest.mark.fmu
@pytest.mark.parametrize("given,expected", [
    (("--steps", 3e-4, "--stop", 1), "--stop 1: the errors are measured after 2 s"),
    (("--steps", 3e-4, "--stop", 4.1), "e.g. 0.00025 or 0.0004"),
    (("--scenario", "fig33"), "--scenario fig33"),
])
def test_convergence_usage_mistakes_exit_2_before_the_run(native_ssp, tmp_path, given, expected):
    line = _usage_line(_cli("convergence", native_ssp, *given, "--outdir", tmp_path), "convergence")
    assert expected in line, line
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("given,expected", [
    (("--perturb", 150), "--perturb 150: allowed range 0 < P < 100"),
    (("--draws", 0), "--draws 0: allowed range >= 1"),
    (("--step", 3e-4), "e.g. 0.00025 or 0.00032"),
])
def test_robustness_usage_mistakes_exit_2_and_write_nothing(tmp_path, given, expected):
    line = _usage_line(_cli("robustness", *given, cwd=tmp_path), "robustness")
    assert expected in line, line
    assert not (tmp_path / "robustness").exists()


# --- figures -------------------------------------------------------------------------------------

@pytest.mark.fmu
@pytest.mark.parametrize("given,expected", [
    (("--stop", 1), "--stop 1: the metrics and the error panels after 2 s need a stop after it"),
    (("--step", 3e-4), "e.g. 0.00025 or 0.00032"),
    (("--stop", 4.0011), "the rate study's step 0.0002 s does not divide it"),
])
def test_figures_usage_mistakes_exit_2_before_any_run(native_ssp, tmp_path, given, expected):
    run = _cli("figures", "--ssp", native_ssp, *given, "--outdir", tmp_path / "out", "--workers", 1)
    line = _usage_line(run, "figures")
    assert expected in line, line
    assert not (tmp_path / "out").exists()


# --- the plot of simulate ------------------------------------------------------------------------

@pytest.mark.fmu
@pytest.mark.parametrize("limited", [False, True])
def test_the_plot_has_an_error_panel_after_the_window_and_says_whether_the_output_is_limited(
        native_ssp, tmp_path, monkeypatch, limited):
    from ehsfmu import cli

    titles, drawn = [], []
    import matplotlib.axes

    shown = matplotlib.axes.Axes.set_title
    monkeypatch.setattr(matplotlib.axes.Axes, "set_title",
                        lambda self, text, *a, **k: (titles.append(text), shown(self, text, *a, **k))[1])
    horizontal = matplotlib.axes.Axes.axhline
    monkeypatch.setattr(matplotlib.axes.Axes, "axhline",
                        lambda self, y=0, *a, **k: (drawn.append(y), horizontal(self, y, *a, **k))[1])
    extra = ["--set", "controller.saturate_output=true"] if limited else []
    assert cli.main(["simulate", str(native_ssp), "--stop", "3", *extra, "--plot", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(drawn) == [-10.0, 10.0]
    assert titles == ["controller output limited to ±10 V (dotted)" if limited else
                      "controller output not limited (saturate_output false); dotted: a real valve's ±10 V"]


# --- --sensor NAME --------------------------------------------------------------------------------

def _without_sensor(root, built, tmp_path):
    """The paper's native package as it was before the sensor: plant.F straight into controller.F_meas."""
    import shutil
    import xml.etree.ElementTree as ET

    from ehsfmu.cosim.ssp import pack_ssp

    ssd = ET.parse(root / "ssp" / "EHSForceControl.ssd")
    namespace = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    elements = ssd.getroot().find("ssd:System/ssd:Elements", namespace)
    elements.remove(next(c for c in elements if c.get("name") == "sensor"))
    connections = ssd.getroot().find("ssd:System/ssd:Connections", namespace)
    for connection in list(connections):
        if connection.get("endElement") == "sensor":
            connection.set("endElement", "controller")
            connection.set("endConnector", "F_meas")
        elif connection.get("startElement") == "sensor":
            connections.remove(connection)
    folder = tmp_path / "nosensor"
    folder.mkdir()
    for scenario in ("fig3", "fig6", "uncertain", "saturated"):
        shutil.copytree(root / "ssp" / scenario, folder / scenario)
    ssd.write(folder / "EHSForceControl.ssd", xml_declaration=True, encoding="UTF-8")
    return pack_ssp(folder / "EHSForceControl.ssd", built / "fmus" / "native", tmp_path / "EHSForceControl.ssp")


@pytest.mark.fmu
@pytest.mark.parametrize("command", ["simulate", "compare", "sweep", "convergence", "tune"])
def test_an_unknown_sensor_condition_is_refused_listing_the_known_ones(native_ssp, tmp_path, command):
    extra = {"sweep": ("--grid", "controller.eps=0.01", "--output", tmp_path / "x.csv"),
             "convergence": ("--outdir", tmp_path), "tune": ("--param", "controller.eps=0.005:0.02", "--no-hf")}
    line = _usage_line(_cli(command, native_ssp, "--sensor", "strain-gauge", *extra.get(command, ())), command)
    assert "--sensor strain-gauge: unknown condition; known are ideal, loadcell, noisy, very-noisy, adc16, " \
           "delay1, delayed, rig" in line, line


@pytest.mark.fmu
@pytest.mark.parametrize("command", ["simulate", "tune"])
def test_a_sensor_condition_on_a_package_without_a_sensor_is_refused(root, built, tmp_path, command):
    package = _without_sensor(root, built, tmp_path)
    assert _cli("simulate", package, "--stop", 0.01).returncode == 0  # the package itself runs
    extra = ("--param", "controller.eps=0.005:0.02", "--no-hf") if command == "tune" else ()
    line = _usage_line(_cli(command, package, "--sensor", "noisy", *extra), command)
    assert "--sensor noisy" in line and "no sensor component" in line, line


@pytest.mark.fmu
def test_a_sensor_condition_sets_the_sensor_and_tells_the_design_and_set_wins(native_ssp, tmp_path):
    import csv

    out = tmp_path / "s.csv"
    run = _cli("sweep", native_ssp.with_name("EHSForceControl_Sampled.ssp"), "--sensor", "rig", "--step", 1e-3,
               "--stop", 3, "--set", "controller.sensor_noise=0.2", "--grid", "sensor.seed=1,2", "--workers", 1,
               "--output", out)
    assert run.returncode == 0, run.stderr
    rows = list(csv.DictReader(out.open()))
    assert [r["sensor.seed"] for r in rows] == ["1", "2"]
    for row in rows:
        assert float(row["sensor.noise_std"]) == 0.5 and float(row["sensor.resolution"]) == 40000 / 2 ** 16
        assert int(row["sensor.delay_samples"]) == 1 and int(row["controller.measurement_delay"]) == 1
        assert float(row["controller.sensor_noise"]) == 0.2  # --set wins over the condition's told σ
    assert rows[0]["max_error"] != rows[1]["max_error"]  # two noise seeds: two runs


@pytest.mark.fmu
def test_simulate_under_a_sensor_condition_differs_from_the_ideal_one_which_is_the_default(native_ssp):
    pi = native_ssp.with_name("EHSForceControl_PI.ssp")
    ideal, noisy = (_cli("simulate", pi, "--step", 1e-3, "--stop", 3, *sensor) for sensor in ((), ("--sensor", "noisy")))
    assert ideal.returncode == 0 and noisy.returncode == 0, ideal.stderr + noisy.stderr
    assert _cli("simulate", pi, "--step", 1e-3, "--stop", 3, "--sensor", "ideal").stdout == ideal.stdout
    assert noisy.stdout != ideal.stdout
    # the metrics are the true force's; under a sensor that is not ideal the reading's error is printed beside them
    assert "F_meas" not in ideal.stdout
    reading = noisy.stdout.strip().splitlines()[-1]
    assert reading.startswith("the sensor's reading: max |F_meas - F| after 2 s = ") and \
        reading.endswith("N (the metrics above are of the true force plant.F)"), reading
    maximum, rms = (float(x) for x in re.findall(r"= (\S+) N, RMS (\S+) N", reading)[0])
    assert 3 * 0.5 < maximum < 6 * 0.5 and rms == pytest.approx(0.5, rel=0.1)  # σ = 0.5 N, white


# --- what docs/command-line.md states -------------------------------------------------------------

@pytest.mark.fmu
def test_the_command_line_page_quotes_the_lines_the_commands_print(native_ssp, tmp_path):
    page = _command_line_page()
    for given in (("--step", 3e-4, "--stop", 1), ("--output-interval", 1.5e-4, "--stop", 1)):
        line = _usage_line(_cli("simulate", native_ssp, *given), "simulate")
        assert f"`{line.removeprefix('ehsfmu simulate: error: ')}`" in page, line
    line = _usage_line(_cli("tune", _sibling(native_ssp, "_PI"), "--param", "controller.Kp=-1:3", "--no-hf"), "tune")
    assert f"`{line.removeprefix('ehsfmu tune: error: ')}`" in page, line


@pytest.mark.fmu
def test_the_command_line_page_counts_the_figures_runs(native_ssp):
    from ehsfmu.studies.figures import FIGURES, RATE_DRAWS, SENSOR_DRAWS, SENSOR_SEEDS, figure_jobs
    from ehsfmu.studies.rate import FORMS, STEPS
    from ehsfmu.studies.sensor_study import FIGURE_CONDITIONS
    from ehsfmu.studies.tuning import default_cases

    page = _command_line_page()
    jobs = figure_jobs(native_ssp, 1e-4, 10.0)
    continuous = sum(job.kind == "continuous" for job in jobs.values())
    assert f"{len(jobs)} runs for the figures, of which {continuous} continuous-time solves" in page
    assert f"then {len(FIGURES)} PNGs drawn on the workers" in page
    cases = len(default_cases(native_ssp.with_name("EHSForceControl_Sampled.ssp"), RATE_DRAWS))
    runs = len(FORMS) * len(STEPS) * cases
    assert f"the rate study's {runs} runs ({len(FORMS)} forms × {len(STEPS)} steps × {cases} cases)" in page
    sensor_cases = len(default_cases(native_ssp.with_name("EHSForceControl_Sampled.ssp"), SENSOR_DRAWS))
    sensor_runs = len(FIGURE_CONDITIONS) * 2 * sensor_cases * SENSOR_SEEDS
    assert f"the sensor study's {sensor_runs} runs ({len(FIGURE_CONDITIONS)} conditions × 2 controllers × " \
           f"{sensor_cases} cases" in page
    assert ", ".join(f"`{c}`" for c in FIGURE_CONDITIONS[:-1]) + f" and `{FIGURE_CONDITIONS[-1]}`" in page


def test_the_command_line_page_lists_every_sensor_condition_with_its_numbers():
    import re

    from ehsfmu.studies.sensors import SENSOR_CONDITIONS

    section = _command_line_page().split("## Sensor conditions")[1].split("## ")[0]
    rows = re.findall(r"\| `([\w-]+)` \| ([\d.]+) \| ([\d.]+) \| (\d+) \| ([\d.]+) \| ([^|]+) \|", section)
    assert [name for name, *_ in rows] == list(SENSOR_CONDITIONS)
    for name, noise, resolution, delay, told, description in rows:
        condition = SENSOR_CONDITIONS[name]
        assert (float(noise), float(resolution), int(delay), float(told), description.strip()) == (
            condition.noise_std, float(f"{condition.resolution:.4g}"), condition.delay_samples,
            float(f"{condition.told_noise:.4g}"), condition.description)
