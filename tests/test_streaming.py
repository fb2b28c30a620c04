"""Results streamed to disk with bounded memory, decimated recording, progress, and limits of the time grid."""
from __future__ import annotations

import csv
import math
import os
import pty
import subprocess
import sys

import numpy as np
import pytest

from ehsfmu.cosim.master import MAX_STEPS, CoSimulation, TimeGrid
from ehsfmu.cosim.results import ArraySink, CsvSink, Decimated
from ehsfmu.studies.metrics import MetricsSink, tracking_metrics
from interrupted import interrupted_simulate

CLI = [sys.executable, "-m", "ehsfmu.cli"]
#: Runs ehsfmu's CLI, then prints the process's peak resident memory [kB] on the last line of stdout.
PEAK_RSS = ("import resource, sys\nfrom ehsfmu.cli import main\nstatus = main(sys.argv[1:])\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\nsys.exit(status)\n")


def _cli(*args, **kwargs):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, **kwargs)


def _metric_line(stdout: str) -> str:
    return next(line for line in stdout.splitlines() if line.startswith("max |e|"))


# --- the time grid --------------------------------------------------------------------------

def test_the_grid_records_every_whole_multiple_of_the_step():
    grid = TimeGrid.of(0.0, 1e-4, 200.0, output_interval=1e-2)
    assert (grid.n, grid.every, grid.recorded) == (2_000_000, 100, 20001)
    assert TimeGrid.of(0.0, 1e-4, 1.0).every == 1


@pytest.mark.parametrize("interval", [1.5e-4, 0.0, -1e-2, math.nan, math.inf])
def test_an_output_interval_that_is_no_positive_multiple_of_the_step_is_refused(interval):
    with pytest.raises(ValueError, match="output interval .* is invalid: allowed a whole positive multiple"):
        TimeGrid.of(0.0, 1e-4, 1.0, output_interval=interval)


@pytest.mark.parametrize("step,stop,text", [(1e-300, 10.0, "allowed at most 1e\\+09 steps"),
                                            (1e-4, 1e12, "allowed at most 1e\\+09 steps"),
                                            (math.inf, 1.0, "step = inf is invalid")])
def test_absurd_steps_and_stop_times_name_the_limit(step, stop, text):
    with pytest.raises(ValueError, match=text):
        TimeGrid.of(0.0, step, stop)
    assert MAX_STEPS == 10 ** 9


# --- sinks ----------------------------------------------------------------------------------

def test_streaming_metrics_equal_the_array_metrics_block_by_block():
    rng = np.random.default_rng(3)
    time_ = np.arange(30001) * 1e-4
    reference = 1200 + 200 * np.sin(2 * time_)
    force = reference - rng.normal(0, 5, time_.size) * np.exp(-time_)
    force[:2000] = 0.0  # outside the band at the start
    v_in = rng.normal(0, 3, time_.size)
    rows = np.column_stack([time_, reference, force, v_in])
    sink = MetricsSink("r", "F", "V")
    sink.open(["time", "r", "F", "V"])
    for start in range(0, len(rows), 4096):  # the master's blocks
        sink.consume(np.arange(start, min(start + 4096, len(rows))), rows[start:start + 4096])
    streamed, whole = sink.metrics, tracking_metrics(time_, reference, force, v_in)
    for name in ("max_error", "rms_error", "time_into_1pct", "peak_vin", "total_variation_vin"):
        assert getattr(streamed, name) == pytest.approx(getattr(whole, name), rel=1e-12), name


def test_decimated_sinks_keep_every_nth_communication_point(tmp_path):
    rows = np.column_stack([np.arange(10) * 0.1, np.arange(10.0)])
    array, csv_sink = Decimated(ArraySink(), 3), Decimated(CsvSink(tmp_path / "r.csv"), 3)
    for sink in (array, csv_sink):
        sink.open(["time", "x"])
        sink.consume(np.arange(0, 5), rows[:5])
        sink.consume(np.arange(5, 10), rows[5:])
        sink.close()
    assert list(array.result["x"]) == [0.0, 3.0, 6.0, 9.0]
    assert csv_sink.rows == 4 and (tmp_path / "r.csv").read_text().splitlines()[1:] == ["0,0", "0.30000000000000004,3",
                                                                                        "0.60000000000000009,6",
                                                                                        "0.90000000000000002,9"]


# --- the master -----------------------------------------------------------------------------

@pytest.mark.fmu
def test_run_stream_and_decimation_give_the_same_rows(native_ssp, tmp_path):
    with CoSimulation(native_ssp, "fig3") as cosim:
        full = cosim.run(step=1e-4, stop=1.0)
        every = cosim.run(step=1e-4, stop=1.0, output_interval=1e-2)
        written = cosim.stream(tmp_path / "fig3.csv", step=1e-4, stop=1.0, output_interval=1e-2)
    assert len(full) == 10001 and len(every) == 101 and written.rows == 101
    assert every.tobytes() == full[::100].tobytes()
    header, *lines = (tmp_path / "fig3.csv").read_text().splitlines()
    assert header.split(",") == list(full.dtype.names)
    from_file = np.array([[float(v) for v in line.split(",")] for line in lines])
    assert np.array_equal(from_file, every.view(np.float64).reshape(101, -1))  # %.17g reads back exactly


@pytest.mark.fmu
def test_a_result_too_large_for_memory_is_refused_before_the_run(native_ssp):
    with CoSimulation(native_ssp, "fig3") as cosim:
        with pytest.raises(ValueError, match="GiB: allowed at most 4 GiB in memory; write it to a file"):
            cosim.run(step=1e-4, stop=1e5)


@pytest.mark.fmu
def test_a_200_s_run_decimated_to_10_ms_has_every_row_the_metrics_of_every_step_and_flat_memory(native_ssp,
                                                                                                 tmp_path):
    """2e6 steps recorded every 1e-2 s: 20001 rows; metrics as with no file at all; the master's peak
    resident memory for 200 s within 20 MB of that for 20 s."""
    peaks, lines = {}, {}
    for stop in (20, 200):
        output = tmp_path / f"soak{stop}.csv"
        run = subprocess.run([sys.executable, "-c", PEAK_RSS, "simulate", str(native_ssp), "--scenario", "fig3",
                              "--stop", str(stop), "--output", str(output), "--output-interval", "1e-2"],
                             capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, run.stderr
        peaks[stop] = int(run.stdout.splitlines()[-1])
        lines[stop] = _metric_line(run.stdout)
    with open(tmp_path / "soak200.csv") as handle:
        rows = list(csv.reader(handle))
    assert len(rows) == 1 + 20001 and all(len(r) == len(rows[0]) for r in rows)
    assert float(rows[-1][0]) == pytest.approx(200.0, abs=1e-9)
    unrecorded = _cli("simulate", native_ssp, "--scenario", "fig3", "--stop", 200, timeout=600)
    assert _metric_line(unrecorded.stdout) == lines[200]
    assert peaks[200] - peaks[20] <= 20 * 1024, peaks


@pytest.mark.fmu
def test_ctrl_c_during_a_long_run_leaves_a_readable_file_whose_last_row_is_complete(native_ssp, tmp_path):
    output = tmp_path / "long.csv"
    returncode, stderr = interrupted_simulate(native_ssp, output)
    assert returncode == 130, stderr
    assert stderr.count("\n") == 1 and "interrupted at t = " in stderr and "rows before it are in" in stderr
    assert_complete_csv(output.read_bytes(), "the {} rows before it are in", stderr)


def assert_complete_csv(data: bytes, count_text: str, message: str) -> None:
    """A CSV file of the writer, every row whole: the last line ends with its newline, every field is the
    ``%.17g`` text of its value (a field cut short reads as another number, so parsing alone cannot tell),
    one time per step of 1e-4 s, and the number of rows ``message`` reports (``count_text`` with {})."""
    assert data.endswith(b"\n"), data[-200:]  # a row cut anywhere, its final field too, has no newline yet
    lines = data.decode().splitlines()
    header, body = lines[0].split(","), [line.split(",") for line in lines[1:]]
    assert len(body) > 1000 and all(len(r) == len(header) for r in body)
    for row in (body[0], body[len(body) // 2], body[-1]):
        assert all("%.17g" % float(v) == v and math.isfinite(float(v)) for v in row), row
    times = np.array([float(r[0]) for r in body])
    assert np.allclose(np.diff(times), 1e-4)
    assert count_text.format(len(body)) in message, message


def test_the_complete_csv_check_tells_a_row_cut_inside_its_final_field(tmp_path):
    """The check above on the writer's file of 1001 rows passes, and fails at every cut inside its last row."""
    rows = np.column_stack([np.arange(1001) * 1e-4, np.sin(np.arange(1001.0)) * 1234.5678901234567])
    sink = CsvSink(tmp_path / "rows.csv")
    sink.open(["time", "plant.F"])
    sink.consume(np.arange(len(rows)), rows)
    sink.close()
    text = (tmp_path / "rows.csv").read_bytes()
    assert_complete_csv(text, "{} rows", "1001 rows")
    last = text.rstrip(b"\n").rfind(b"\n") + 1
    for cut in range(last + 1, len(text)):  # every cut inside the last row, its final field included
        with pytest.raises(AssertionError):
            assert_complete_csv(text[:cut], "{} rows", "1001 rows")


@pytest.mark.fmu
@pytest.mark.parametrize("args,text", [(("--output-interval", "1.5e-4"), "is not a whole multiple of the step"),
                                       (("--output-interval", "0"), "allowed range > 0"),
                                       (("--step", "1e-300"), "allowed at most 1e+09 steps"),
                                       (("--stop", "1e12"), "allowed at most 1e+09 steps")])
def test_bad_grid_arguments_are_one_line_and_a_failing_exit(native_ssp, args, text):
    run = _cli("simulate", native_ssp, *args)
    assert run.returncode in (1, 2) and run.stderr.count("\n") == 1 and text in run.stderr, run.stderr
    assert "Traceback" not in run.stderr


@pytest.mark.fmu
def test_progress_shows_on_a_terminal_and_not_on_a_pipe(native_ssp):
    quiet = _cli("simulate", native_ssp, "--scenario", "fig3", "--stop", 3)
    assert quiet.returncode == 0 and quiet.stderr == ""
    controller, terminal = pty.openpty()
    process = subprocess.Popen([*CLI, "simulate", str(native_ssp), "--scenario", "fig3", "--stop", "30"],
                               stdout=subprocess.PIPE, stderr=terminal)
    os.close(terminal)
    seen = b""
    try:
        while chunk := os.read(controller, 4096):
            seen += chunk
    except OSError:  # the terminal closed with the process
        pass
    os.close(controller)
    assert process.wait(timeout=120) == 0
    assert b"EHSForceControl.ssp fig3" in seen and b"step/s" in seen
