"""What the docs show a new user, run as they show it: the Python API example and the figures they state."""
from __future__ import annotations

import csv
import re

import numpy as np
import pytest

from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS

pytestmark = pytest.mark.fmu


def _blocks(page: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", page, re.S | re.M)


def test_the_python_api_example_runs_and_prints_what_the_page_shows(root, built, tmp_path, monkeypatch, capsys):
    page = (root / "docs" / "python-api.md").read_text()
    (code,), (shown,) = _blocks(page, "python"), _blocks(page, "text")
    (tmp_path / "ssp").symlink_to(built / "ssp")  # the page's paths, relative to the project folder
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(code, "docs/python-api.md", "exec"), namespace)
    assert capsys.readouterr().out == shown
    with open(tmp_path / "run.csv") as handle:
        rows = list(csv.reader(handle))
    assert len(rows) == 1 + namespace["written"].rows == 1 + 10001
    assert rows[0][:2] == ["time", "reference.F_ref"] and float(rows[-1][0]) == pytest.approx(10.0)
    in_memory, streamed = namespace["metrics"], namespace["streamed"].metrics
    assert in_memory.max_error <= 0.01  # the integral variant's bound on the realistic actuator
    assert streamed.max_error == pytest.approx(in_memory.max_error, rel=1e-12)


def test_fmpy_simulate_ssp_discards_the_piobc_package_at_its_step_and_runs_it_at_a_quarter(built):
    from fmpy.ssp.simulation import simulate_ssp as fmpy_simulate_ssp

    package = str(built / "ssp" / "native" / "EHSForceControl_PIOBC.ssp")
    with pytest.raises(Exception, match="discard"):
        fmpy_simulate_ssp(package, stop_time=1.0, step_size=1e-4)
    result = fmpy_simulate_ssp(package, stop_time=1.0, step_size=2.5e-5)
    assert len(result) == 40000 and np.all(np.isfinite(result["plant.F"]))


def test_the_cross_check_replay_differs_by_what_the_page_states(root, built):
    """fmpy's simulate_fmu replaying the cross-check inputs of every native FMU: the largest difference
    from the references, and where it is, as docs/import-into-other-tools.md states them."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    page = (root / "docs" / "import-into-other-tools.md").read_text()
    stated = re.search(r"differs from the references by at most (\S+) \((\w+)'s `(\w+)`", page)
    worst = (0.0, None, None)
    for name in FMU_SCRIPTS:
        folder = built / "fmus" / "cross-check" / name
        options = dict(line.split(", ") for line in (folder / f"{name}_ref.opt").read_text().splitlines())
        reference = read_csv(str(folder / f"{name}_ref.csv"))
        inputs = folder / f"{name}_in.csv"
        result = simulate_fmu(str(built / "fmus" / "native" / f"{name}.fmu"), start_time=float(options["StartTime"]),
                              stop_time=float(options["StopTime"]), output_interval=float(options["StepSize"]),
                              input=read_csv(str(inputs)) if inputs.exists() else None,
                              output=list(reference.dtype.names[1:]))
        for column in reference.dtype.names[1:]:
            worst = max(worst, (float(np.abs(result[column] - reference[column]).max()), name, column))
    assert (float(f"{worst[0]:.3g}"), worst[1], worst[2]) == (float(stated[1]), stated[2], stated[3])
