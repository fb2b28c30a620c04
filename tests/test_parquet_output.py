"""Parquet output of ``ehsfmu simulate`` and ``ehsfmu sweep`` (the ``parquet`` extra), whole and interrupted.

docs/command-line.md and docs/co-simulation.md: ``--output NAME.parquet`` streams the same rows as
the CSV (one row group per block of 4096 rows); if an FMU fails midway or on Ctrl-C the file holds
every row up to the last complete step and the error line says how many; a sweep's table is the
same in either format, and Ctrl-C keeps the finished runs.
"""
from __future__ import annotations

import csv
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from interrupted import interrupted_simulate, interrupted_sweep

pq = pytest.importorskip("pyarrow.parquet", reason="Parquet output needs the [parquet] extra (pyarrow)")

pytestmark = pytest.mark.fmu

CLI = [sys.executable, "-m", "ehsfmu.cli"]
BLOCK = 4096  # rows per block of the master (docs/co-simulation.md), one row group each


def _cli(*args, **kwargs):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=600, **kwargs)


def _csv_rows(path):
    with open(path) as handle:
        header, *rows = list(csv.reader(handle))
    return header, np.array(rows, dtype=np.float64)


def _parquet_rows(path):
    table = pq.read_table(str(path))
    return table.column_names, np.column_stack([table.column(name).to_numpy() for name in table.column_names])


def test_simulate_writes_the_rows_of_the_csv_bit_for_bit_one_row_group_per_block(native_ssp, tmp_path):
    runs = {suffix: _cli("simulate", native_ssp, "--scenario", "fig3", "--stop", "3", "--output",
                         tmp_path / f"run{suffix}") for suffix in (".csv", ".parquet")}
    for suffix, run in runs.items():
        assert run.returncode == 0, (suffix, run.stderr)
    assert runs[".csv"].stdout.replace(".csv", "") == runs[".parquet"].stdout.replace(".parquet", "")
    header, text_rows = _csv_rows(tmp_path / "run.csv")
    names, rows = _parquet_rows(tmp_path / "run.parquet")
    assert names == header and rows.shape == text_rows.shape == (30001, len(header))
    # %.17g reads back to the same double: bit for bit, but for the sign of zero, which the CSV leaves out
    # (it writes -0.0 as 0) and Parquet keeps (the reference's d2F_ref is -0.0 at t = 0)
    assert (rows + 0.0).tobytes() == text_rows.tobytes()
    assert np.signbit(rows[0, header.index("reference.d2F_ref")]) and rows[0, header.index("reference.d2F_ref")] == 0
    assert pq.ParquetFile(str(tmp_path / "run.parquet")).metadata.num_row_groups == math.ceil(30001 / BLOCK)
    assert all(str(pq.read_schema(str(tmp_path / "run.parquet")).field(n).type) == "double" for n in names)


def test_simulate_parquet_records_every_output_interval(native_ssp, tmp_path):
    run = _cli("simulate", native_ssp, "--scenario", "fig3", "--stop", "2.5", "--output-interval", "0.01",
               "--output", tmp_path / "decimated.parquet")
    assert run.returncode == 0, run.stderr
    names, rows = _parquet_rows(tmp_path / "decimated.parquet")
    assert names[0] == "time" and len(rows) == 251
    np.testing.assert_allclose(rows[:, 0], np.arange(251) * 0.01, rtol=0, atol=1e-12)


def _assert_rows_up_to_the_end(path, stderr):
    """A readable file of consecutive steps of 1e-4 s, finite, as many rows as the error line says."""
    names, rows = _parquet_rows(path)
    assert names[0] == "time" and len(rows) > 1000
    assert np.allclose(np.diff(rows[:, 0]), 1e-4) and np.all(np.isfinite(rows[-1]))
    assert f"the {len(rows)} rows before it are in" in stderr, stderr
    return rows


def test_an_fmu_failing_midway_leaves_a_readable_parquet_file_with_the_rows_before_it(native_ssp, tmp_path):
    """The reconstructed PIOBC with the paper's gains under Jacobi fails at 0.2205 s (tests/test_stepper.py)."""
    output = tmp_path / "failed.parquet"
    paper = Path(__file__).resolve().parents[1] / "ssp" / "fig3" / "PIOBC_paper.ssv"
    run = _cli("simulate", native_ssp.with_name("EHSForceControl_PIOBC.ssp"), "--scenario", "fig3",
               "--algorithm", "jacobi", "--stop", "2", "--parameters", paper, "--output", output)
    assert run.returncode == 1 and run.stderr.count("\n") == 1 and "ChamberVolumeError" in run.stderr, run.stderr
    rows = _assert_rows_up_to_the_end(output, run.stderr)
    failed_at = float(re.search(r"failed in doStep at t = (\S+) s", run.stderr).group(1))
    assert failed_at == pytest.approx(0.2205, abs=1e-12)
    assert rows[-1, 0] == pytest.approx(failed_at, abs=1e-9)  # every row up to the step that failed


def test_ctrl_c_during_a_long_run_leaves_a_readable_parquet_file(native_ssp, tmp_path):
    output = tmp_path / "long.parquet"
    returncode, stderr = interrupted_simulate(native_ssp, output)
    assert returncode == 130, stderr
    assert stderr.count("\n") == 1 and "interrupted at t = " in stderr
    _assert_rows_up_to_the_end(output, stderr)


def _sweep(native_ssp, output, *more):
    return _cli("sweep", native_ssp, "--scenario", "fig3", "--grid", "controller.Gamma=500,1000",
                "--grid", "controller.eps=0.01,0.02", "--stop", "3", "--workers", "2", "--output", output, *more)


def test_sweep_writes_the_table_of_the_csv_as_parquet(native_ssp, tmp_path):
    for suffix in (".csv", ".parquet"):
        run = _sweep(native_ssp, tmp_path / f"table{suffix}")
        assert run.returncode == 0, run.stderr
    with open(tmp_path / "table.csv") as handle:
        text = list(csv.DictReader(handle))
    table = pq.read_table(str(tmp_path / "table.parquet")).to_pylist()
    assert len(table) == len(text) == 4 and list(table[0]) == list(text[0])
    for written, read in zip(table, text):
        assert written["status"] == read["status"] == "ok"
        for name, value in written.items():
            if isinstance(value, float):
                assert value == float(read[name]) or (math.isnan(value) and read[name] == "nan"), name
            else:
                assert str(value) == read[name], name


def test_ctrl_c_stops_a_parquet_sweep_and_keeps_the_finished_runs(native_ssp, tmp_path):
    table = tmp_path / "partial.parquet"
    returncode, seen = interrupted_sweep(native_ssp, table)
    assert returncode == 130, seen
    rows = pq.read_table(str(table)).to_pylist()
    assert 1 <= len(rows) < 8 and all(r["status"] == "ok" for r in rows), rows
    assert f"{len(rows)} of 8 runs finished, written to {table}" in seen
