"""The compiled step loop (ehsfmu.cosim.stepper) gives the Python loop's rows, bit for bit, and its failures."""
from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from ehsfmu.cosim import stepper
from ehsfmu.cosim.master import CoSimulation, CoSimulationError


def _both(package, scenario, algorithm, stop=1.0, parameters=None):
    outcomes = []
    for compiled in (False, True):
        with CoSimulation(package, scenario, parameters) as cosim:
            cosim.compiled = compiled
            try:
                outcomes.append(("ok", cosim.run(step=1e-4, stop=stop, algorithm=algorithm).tobytes()))
            except CoSimulationError as error:
                outcomes.append((str(error), error.component, error.time, error.result.tobytes()))
    return outcomes


@pytest.fixture(scope="module")
def compiled_library():
    # where a compiler exists and the loop does not compile, library() raises (an error here, not a skip)
    lib = stepper.library()
    if lib is None:
        assert stepper.find_compiler() is None or os.environ.get("EHSFMU_PYTHON_LOOP") is not None
        pytest.skip("no C compiler (cc, gcc or $CC): the master keeps its Python loop")
    return lib


@pytest.mark.fmu
@pytest.mark.parametrize("edition", ["native", "fmi3"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_compiled_loop_gives_the_python_loops_rows(built, compiled_library, edition, algorithm):
    for package, scenario in (("EHSForceControl", "fig3"), ("EHSForceControl_PI", "saturated"),
                              ("EHSForceControlHF", "uncertain")):
        python, compiled = _both(built / "ssp" / edition / f"{package}.ssp", scenario, algorithm)
        assert python == compiled and python[0] == "ok", (package, scenario)


@pytest.mark.fmu
def test_a_failure_in_the_compiled_loop_is_the_python_loops_failure(built, compiled_library):
    """The reconstructed PIOBC with the paper's gains and Jacobi (two steps of delay with the sensor) drives the plant
    into the chamber singularity (without the sensor it was the controller's model, at 0.8504 s)."""
    from ehsfmu.studies.piobc_sets import paper_piobc

    python, compiled = _both(built / "ssp" / "native" / "EHSForceControl_PIOBC.ssp", "fig3", "jacobi", stop=1.0,
                             parameters=paper_piobc())
    assert python == compiled
    assert python[0].startswith("plant failed in doStep at t = 0.2205 s: ChamberVolumeError")


def test_pythonfmu_fmus_keep_the_python_loop(built):
    from fmpy import read_model_description

    descriptions = [read_model_description(str(p)) for p in (built / "fmus").glob("*.fmu")]
    native = [read_model_description(str(p)) for p in (built / "fmus" / "native").glob("*.fmu")]
    assert descriptions and not stepper.suits(descriptions)
    assert native and stepper.suits(native)


# --- a compiler that fails is an error, no compiler at all is the Python loop -------------------------

@pytest.fixture
def fresh_library(monkeypatch):
    """This process's compiled library forgotten, so the next run builds it again."""
    monkeypatch.setattr(stepper, "_LIBRARY", [])
    monkeypatch.delenv("EHSFMU_PYTHON_LOOP", raising=False)


@pytest.fixture
def broken_stepper(fresh_library, monkeypatch, tmp_path):
    """The compiled loop's sources with an ``#error`` at the end of stepper.c (copies in tmp_path)."""
    sources = []
    for source in stepper.SOURCES:
        copy = tmp_path / source.name
        shutil.copy(source, copy)
        sources.append(copy)
    sources[0].write_text(sources[0].read_text() + "\n#error stepper broken on purpose\n")
    monkeypatch.setattr(stepper, "SOURCES", tuple(sources))
    return sources[0]


@pytest.mark.skipif(stepper.find_compiler() is None, reason="no C compiler")
def test_a_loop_that_does_not_compile_is_an_error_with_the_compilers_message(broken_stepper):
    with pytest.raises(stepper.CompileError, match="stepper broken on purpose") as raised:
        stepper.library()
    assert "did not compile" in str(raised.value) and str(broken_stepper) in str(raised.value)
    with pytest.raises(stepper.CompileError, match="stepper broken on purpose"):  # kept, not retried as None
        stepper.library()


@pytest.mark.fmu
@pytest.mark.skipif(stepper.find_compiler() is None, reason="no C compiler")
def test_the_master_does_not_fall_back_to_the_python_loop_when_the_loop_does_not_compile(native_ssp, broken_stepper):
    with CoSimulation(native_ssp, "fig3") as cosim:
        assert cosim.compiled
        with pytest.raises(stepper.CompileError, match="stepper broken on purpose"):
            cosim.run(step=1e-4, stop=0.01)


@pytest.mark.fmu
def test_without_any_compiler_the_master_runs_its_python_loop(native_ssp, fresh_library, monkeypatch):
    with CoSimulation(native_ssp, "fig3") as cosim:
        cosim.compiled = False
        python = cosim.run(step=1e-4, stop=0.05)
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(stepper.shutil, "which", lambda name, *args, **kwargs: None)
    assert stepper.library() is None
    with CoSimulation(native_ssp, "fig3") as cosim:
        assert cosim.compiled  # asked for, not available: the Python loop, the same rows
        without = cosim.run(step=1e-4, stop=0.05)
    assert len(without) == 501 and np.all(np.isfinite(without["plant.F"]))
    assert without.tobytes() == python.tobytes()
