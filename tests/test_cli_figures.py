"""What ``ehsfmu figures`` draws, looked at as a reader would: nothing hides another curve, a flat line says it is a
floor, the tick labels do not crowd. Drawn from made-up runs (the drawing, not the runs, is under test)."""
from __future__ import annotations

import numpy as np
import pytest

from ehsfmu.studies import figures


def _run(time, force, vin, reference=None, fhat=None):
    reference = 1200.0 + 200.0 * np.sin(2.0 * time) if reference is None else reference
    nan = np.full_like(time, np.nan)
    return {"time": time, "r": reference, "F": force, "Fhat": force if fhat is None else fhat, "Vin": vin,
            "dF": nan, "dFhat": nan, "s": nan}


@pytest.fixture
def drawn(monkeypatch, tmp_path):
    """``draw(name, runs)``: the matplotlib figure a drawing function made, before it is saved and closed."""
    made = {}
    monkeypatch.setattr(figures._Drawing, "save", lambda self, fig, name, margins: made.setdefault("fig", fig))

    def draw(function, runs):
        function(figures._Drawing(runs, tmp_path, 1e-4, 10.0, figures.BASELINES))
        return made.pop("fig")

    return draw


def _lines(ax) -> list[str]:
    return [line.get_label() for line in ax.get_lines()]


def test_the_realistic_actuator_draws_piobcs_switching_voltage_apart_and_the_legends_beside_the_axes(drawn):
    time = np.linspace(0.0, 10.0, 2001)
    tracking = 1200.0 + 200.0 * np.sin(2.0 * time)
    runs = {}
    for name in ("HOSMC", *figures.HF_VARIANTS, *figures.BASELINES):
        switching = name == "PIOBC"
        vin = 10.0 * np.sign(np.sin(3000.0 * time)) if switching else 2.0 * np.sin(2.0 * time)
        runs[f"fig3 co-simulation, HF plant, {name}"] = _run(time, tracking - 1.0, vin)
        runs["fig3 co-simulation" + ("" if name == "HOSMC" else f", {name}")] = _run(time, tracking, vin)
    fig = drawn(figures._realistic_actuator, runs)
    *_, voltages, piobc = fig.axes
    assert "PIOBC" not in _lines(voltages) and {"HOSMC", "PI"} <= set(_lines(voltages))
    assert [label for label in _lines(piobc) if not label.startswith("_")] == ["PIOBC"]
    fig.canvas.draw()
    for ax in fig.axes:  # each legend right of its axes: on no curve
        assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1


def test_fig4_labels_at_most_four_decades_either_side_of_zero(drawn):
    time = np.linspace(0.0, 10.0, 2001)
    reference = 1200.0 + 200.0 * np.sin(2.0 * time)
    runs = {}
    # as in the paper's figure: the continuous PI's error is ~10 N beside HOSMC's 5e-5 N, 7 decades over 1e-6
    for kind, error, pi in (("co-simulation", 3.0, 2.0), ("continuous", 5e-5, 2e5)):
        for suffix, scale in (("", 1.0), (", PIOBC", 30.0), (", PI", pi)):
            runs[f"fig3 {kind}{suffix}"] = _run(time, reference - scale * error * np.sin(2.0 * time), time * 0)
    fig = drawn(figures._fig4, runs)
    for ax in fig.axes[1:]:
        ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
        assert 0.0 in ticks and len(ticks) <= 9, ticks


def test_fig2_says_when_an_error_lies_on_the_plots_floor(drawn):
    time = np.linspace(0.0, 10.0, 2001)
    force = 1200.0 + 200.0 * np.sin(2.0 * time)
    runs = {}
    for kind, error in (("co-simulation", 1e-2), ("continuous", 0.0)):
        for suffix in ("", ", PIOBC", ", PI"):
            runs[f"fig3 {kind}{suffix}"] = _run(time, force, time * 0, fhat=force + error if suffix != ", PI"
                                                else np.full_like(time, np.nan))
    fig = drawn(figures._fig2, runs)
    cosimulation, continuous = fig.axes
    assert [t.get_text() for t in cosimulation.texts] == []
    assert [t.get_text() for t in continuous.texts] == [
        f"on the plot's floor ({figures.FIG2_FLOOR:g} N) throughout:\nHO's |F - F̂| is exactly 0\n"
        "PIO's |F - F̂| is exactly 0"]


@pytest.mark.fmu
def test_the_figures_write_the_sensor_study_from_the_native_packages(built, monkeypatch, tmp_path):
    """``sensor.png`` and ``sensor.md`` of ``ehsfmu figures``: every condition a row, run on the native packages
    beside a pythonfmu ``--ssp`` (here on two conditions and one draw, 3 s runs, to keep the test short)."""
    from ehsfmu.studies import sensor_study

    monkeypatch.setattr(sensor_study, "FIGURE_CONDITIONS", ("ideal", "delay1"))
    monkeypatch.setattr(figures, "SENSOR_DRAWS", 1)
    said = []
    written = figures.write_sensor(tmp_path, built / "ssp" / "EHSForceControl.ssp", workers=1, log=said.append,
                                   stop=3.0)
    assert written == [tmp_path / "sensor.png", tmp_path / "sensor.md"]
    assert all(path.stat().st_size > 0 for path in written)
    table = (tmp_path / "sensor.md").read_text()
    rows = [line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| ") and "0.001" in line]
    assert rows == ["ideal", "delay1"]
    assert said == [f"sensor study: 2 sensor conditions, the design and the PI at h = 0.001 s, 1 draw on "
                    f"{built / 'ssp' / 'native'} ..."]


def test_the_figures_write_the_sensor_study_after_the_rate_study(monkeypatch, tmp_path):
    """The whole job's tables: metrics.md, then the rate study, then the sensor study, all returned."""
    calls = []
    monkeypatch.setattr(figures, "_write_table", lambda *args: calls.append("metrics") or [tmp_path / "metrics.md"])
    monkeypatch.setattr(figures, "write_rate", lambda *args: calls.append("rate") or [tmp_path / "rate.png"])
    monkeypatch.setattr(figures, "write_sensor", lambda *args: calls.append("sensor") or [tmp_path / "sensor.png"])
    written = figures._write_tables([], tmp_path, tmp_path / "EHSForceControl.ssp", 1e-4, 10.0, {}, {}, 2, print)
    assert calls == ["metrics", "rate", "sensor"]
    assert written == [tmp_path / "metrics.md", tmp_path / "rate.png", tmp_path / "sensor.png"]
