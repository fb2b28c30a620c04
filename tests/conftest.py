"""Shared fixtures: the project root and the FMUs and SSP built once per test run.

The suite runs on worker processes (pytest-xdist, ``-n auto`` in ``pyproject.toml``). What
is expensive to build (every edition's FMUs and packages, the C model library) is built
once per run, by the first worker that needs it, into the run's shared temporary folder;
the others wait on a file lock and use it (:func:`shared_folder`).
"""
from __future__ import annotations

import fcntl
import importlib.util
import os
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def pytest_sessionfinish(session, exitstatus):
    session.config._ehsfmu_exitstatus = int(exitstatus)


def pytest_unconfigure(config):
    """End the test process without the FMU binaries' native teardown (see ehsfmu.master.exit_process)."""
    from ehsfmu.cosim.master import exit_process, fmus_loaded

    if fmus_loaded():
        exit_process(getattr(config, "_ehsfmu_exitstatus", 1))


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


def shared_folder(tmp_path_factory, name: str, make) -> Path:
    """The folder ``name`` of this test run, filled once by ``make(folder)``, whichever worker asks first.

    Under pytest-xdist every worker has its own temporary folder inside the run's
    folder; the shared one sits beside them. A build that failed leaves no mark, so
    the next worker that asks tries again (and fails the same way, in its own tests).
    """
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    folder = base / f"shared-{name}"
    with open(base / f"shared-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / ".complete").is_file():
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            make(folder)
            (folder / ".complete").touch()
    return folder


@pytest.fixture(scope="session")
def built(tmp_path_factory) -> Path:
    """A folder with fmus/*.fmu and ssp/*.ssp of every edition built from this checkout (once per run)."""
    from ehsfmu.build import build_all

    return shared_folder(tmp_path_factory, "built", lambda out: build_all(ROOT, out=out))


@pytest.fixture(scope="session")
def ssp(built) -> Path:
    return built / "ssp" / "EHSForceControl.ssp"


@pytest.fixture(scope="session")
def native_ssp(built) -> Path:
    """The paper's package with the native FMI 2.0 FMUs."""
    path = built / "ssp" / "native" / "EHSForceControl.ssp"
    if not path.is_file():
        pytest.skip("the native edition was not built (no C compiler)")
    return path


@pytest.fixture(scope="session")
def fmi3(built) -> Path:
    """The folder of the FMI 3.0 packages (SSP 2.0)."""
    folder = built / "ssp" / "fmi3"
    if not (folder / "EHSForceControl.ssp").is_file():
        pytest.skip("the FMI 3.0 edition was not built (no C compiler)")
    return folder


@pytest.fixture(scope="session")
def native_models(tmp_path_factory):
    """The C model files of the native edition in one ctypes library (every function visible).

    ``EHSFMU_NATIVE_MODULES=model,integrators,plant`` restricts the build to those files.
    """
    import ctypes

    from ehsfmu.fmi.native_edition import NativeBuildError, build_model_library, find_compiler

    if find_compiler() is None:
        pytest.skip("no C compiler")
    modules = os.environ.get("EHSFMU_NATIVE_MODULES")

    def make(folder: Path) -> None:
        library = build_model_library(folder, modules=modules.split(",") if modules else None)
        (folder / "library").write_text(str(library))

    try:
        folder = shared_folder(tmp_path_factory, f"native_models-{modules or 'all'}", make)
    except NativeBuildError as error:
        pytest.fail(str(error))
    return ctypes.CDLL((folder / "library").read_text())


def load_adapter(name: str):
    """The slave class of ``fmus/<name>.py``, imported as a plain module (no FMU build)."""
    module_name = f"_adapter_{name}"
    if module_name not in sys.modules:
        spec = importlib.util.spec_from_file_location(module_name, ROOT / "fmus" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module
        spec.loader.exec_module(module)
    return getattr(sys.modules[module_name], name)


def initialized_adapter(name: str, **values):
    """The pythonfmu adapter ``name`` in-process, Reals set by name, initialized: ``(slave, refs)``."""
    slave = load_adapter(name)(instance_name=name)
    refs = {v.name: vr for vr, v in slave.vars.items()}
    for key, value in values.items():
        slave.set_real([refs[key]], [value])
    slave.setup_experiment(0.0, None, None)
    slave.exit_initialization_mode()
    return slave, refs
