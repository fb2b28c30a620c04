"""Shared fixtures: the project root and the FMUs and SSP built once per test run; the skip policy.

The suite runs on worker processes (pytest-xdist, ``-n auto`` in ``pyproject.toml``). What
is expensive to build (every edition's FMUs and packages, the C model library) is built
once per run, by the first worker that needs it, into the run's shared temporary folder;
the others wait on a file lock and use it (:func:`shared_folder`).

Where a C compiler exists, a native build that fails is an error of the tests that need it,
never a skip. With ``CI=true`` a skip that ``tests/allowed_skips.txt`` does not list fails
the run (:func:`pytest_sessionfinish`); ``-rfEs`` (``pyproject.toml``) prints every skip with its
reason.
"""
from __future__ import annotations

import fcntl
import fnmatch
import importlib.util
import os
import shutil
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The skips a CI run may have: ``test id pattern | text of the skip's reason | why it is allowed``.
ALLOWED_SKIPS = Path(__file__).resolve().parent / "allowed_skips.txt"


# --- the skip policy ------------------------------------------------------------------------

@dataclass(frozen=True)
class AllowedSkip:
    """One entry of :data:`ALLOWED_SKIPS`: tests matching ``pattern`` may skip with ``reason`` in the message."""

    pattern: str
    reason: str
    why: str

    def allows(self, nodeid: str, message: str) -> bool:
        return fnmatch.fnmatchcase(nodeid, self.pattern) and self.reason in message


def read_allowed_skips(path: Path = ALLOWED_SKIPS) -> list[AllowedSkip]:
    """The entries of the allowed-skips file (``#`` comments and blank lines aside); a malformed line is an error."""
    entries = []
    for number, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        fields = [field.strip() for field in line.split(" | ")]
        if len(fields) != 3 or not all(fields):
            raise pytest.UsageError(f"{path}:{number}: expected 'test id pattern | text of the skip's reason | "
                                    f"why it is allowed', got {line!r}")
        entries.append(AllowedSkip(*fields))
    return entries


def _ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


#: (test id, reason) of every skip reported in this process (the controller's sees all workers' reports).
_SKIPS: list[tuple[str, str]] = []


def _skip_message(report) -> str:
    longrepr = report.longrepr
    message = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
    return message.removeprefix("Skipped: ")


def pytest_runtest_logreport(report):
    if report.skipped and not hasattr(report, "wasxfail"):
        _SKIPS.append((report.nodeid, _skip_message(report)))


def pytest_collectreport(report):
    if report.skipped:  # a whole module skipped (pytest.importorskip, allow_module_level)
        _SKIPS.append((report.nodeid, _skip_message(report)))


def _unexpected_skips(allowed: list[AllowedSkip]) -> list[tuple[str, str]]:
    return [(nodeid, message) for nodeid, message in _SKIPS
            if not any(entry.allows(nodeid, message) for entry in allowed)]


def pytest_sessionfinish(session, exitstatus):
    """With ``CI=true``, a skip not in :data:`ALLOWED_SKIPS` fails the run (on the controller, under xdist)."""
    config = session.config
    if _ci() and not hasattr(config, "workerinput"):
        unexpected = _unexpected_skips(read_allowed_skips())
        config._ehsfmu_unexpected_skips = unexpected
        if unexpected and session.exitstatus == pytest.ExitCode.OK:
            session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    unexpected = getattr(config, "_ehsfmu_unexpected_skips", None)
    if unexpected is None:
        return
    if unexpected:
        terminalreporter.section("unexpected skips (CI=true)", sep="=", red=True, bold=True)
        for nodeid, message in unexpected:
            terminalreporter.line(f"UNEXPECTED SKIP {nodeid}: {message}")
        terminalreporter.line(f"{len(unexpected)} skip(s) not in {ALLOWED_SKIPS.relative_to(ROOT)}: the run fails. "
                              "Install what they need (.ci/run), fix what they hide, or list them with the reason.")
    else:
        terminalreporter.line(f"CI: every skip is in {ALLOWED_SKIPS.relative_to(ROOT)} ({len(_SKIPS)} skipped)")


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


class BuildFailed(RuntimeError):
    """The build of the tests' FMUs failed though a C compiler exists (the build's messages in it)."""


def build_for_tests(out: Path) -> None:
    """``build_all`` into ``out``; where a C compiler exists, a native edition or platform that fails is an error.

    ``build_all`` leaves a native edition out with a warning when its sources do not compile,
    and a cross platform out when its compiler fails; here both raise :class:`BuildFailed`
    with the compiler's message. A platform whose cross compiler is missing stays a warning
    (its tests skip, naming it; a CI run fails on those skips, tests/allowed_skips.txt).
    """
    from ehsfmu.build import build_all
    from ehsfmu.fmi.native_edition import find_compiler

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        build_all(ROOT, out=out)
    messages = [str(w.message) for w in caught]
    failed = [m for m in messages if "did not build" in m or "did not compile" in m]
    if find_compiler() is not None:
        missing = [edition for edition in ("native", "fmi3")
                   if not (out / "ssp" / edition / "EHSForceControl.ssp").is_file()]
        if failed or missing:
            raise BuildFailed("the native build failed with a C compiler present"
                              + (f" (no {', '.join(missing)} packages)" if missing else "") + ":\n"
                              + "\n".join(failed or messages))
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


@pytest.fixture(scope="session")
def built(tmp_path_factory) -> Path:
    """A folder with fmus/*.fmu and ssp/*.ssp of every edition built from this checkout (once per run)."""
    return shared_folder(tmp_path_factory, "built", build_for_tests)


@pytest.fixture(scope="session")
def ssp(built) -> Path:
    return built / "ssp" / "EHSForceControl.ssp"


def _native_edition_missing(what: str):
    """Skip without a C compiler; with one, the build would have raised: a missing package is a failure."""
    from ehsfmu.fmi.native_edition import find_compiler

    if find_compiler() is not None:
        pytest.fail(f"{what} is missing though a C compiler exists")
    pytest.skip(f"{what} was not built (no C compiler)")


@pytest.fixture(scope="session")
def native_ssp(built) -> Path:
    """The paper's package with the native FMI 2.0 FMUs."""
    path = built / "ssp" / "native" / "EHSForceControl.ssp"
    if not path.is_file():
        _native_edition_missing("the native edition")
    return path


@pytest.fixture(scope="session")
def fmi3(built) -> Path:
    """The folder of the FMI 3.0 packages (SSP 2.0)."""
    folder = built / "ssp" / "fmi3"
    if not (folder / "EHSForceControl.ssp").is_file():
        _native_edition_missing("the FMI 3.0 edition")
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
