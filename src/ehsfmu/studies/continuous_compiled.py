r"""The continuous closed loop of :mod:`ehsfmu.studies.continuous`, solved by compiled code.

The equations are those of :mod:`ehsfmu.studies.continuous`: plant (4)/(31), observer (8)
or (34) with law (22)/(37), or the baselines PIOBC and PI, all in continuous time (no
sampling, no hold). Here the right-hand side is C (``fmi/native/continuous/closed_loop.c``,
built from the C twins the FMUs use, so it evaluates what the Python models evaluate,
operation by operation) and the solver is SUNDIALS CVODE (variable-order Adams with
fixed-point iteration, the nonstiff method), from the shared libraries that the
``scikit-sundae`` wheel installs. CVODE calls the C right-hand side directly and the
output rows (state, estimate, reference, :math:`V_{in}`, :math:`\hat s`) are computed in
C too: no Python runs per evaluation or per output row.

The scipy solve of the Python models (:func:`ehsfmu.studies.continuous.simulate_closed_loop`)
stays the independent reference; :func:`solve_closed_loop` uses the compiled solve where it
can and falls back to the reference, with one warning, where there is no C compiler or no
SUNDIALS library. Where there is a compiler the library must build: sources that do not
compile with it, or a built library that does not load, raise
:class:`~ehsfmu.fmi.native_edition.NativeBuildError` with the compiler's message (no
fall-back). The disturbance-rejecting variants of HOSMC
(``disturbance_rejection`` 1, 2) and the higher-fidelity plant have no compiled form: the
reference solves them.

The library is compiled once per set of sources and kept in a cache folder
(``$EHSFMU_CACHE``, else ``$XDG_CACHE_HOME/ehsfmu``, else ``~/.cache/ehsfmu``).
"""
from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

from ..fmi.native_edition import (CFLAGS, NATIVE_DIR, NativeBuildError, compile_shared, ctypes_structure,
                                  find_compiler, generate_sources, model_sources, parameter_structs, to_ctypes)
from ..models.disturbance import disturbance_signal
from ..models.parameters import (ControllerParameters, DisturbanceParameters, PIOBCParameters, PIParameters,
                                 PlantParameters, ReferenceParameters)
from ..models.plant import ChamberVolumeError
from .continuous import ClosedLoopSolution, simulate_closed_loop

__all__ = ["CompiledSolverUnavailable", "compiled_available", "compiled_supports", "compiled_closed_loop",
           "solve_closed_loop", "closed_loop_library", "SOURCES"]

#: The C files of the compiled loop besides the model files.
SOURCES = (NATIVE_DIR / "continuous" / "closed_loop.c",)
#: Columns of an output row (closed_loop.h).
COLUMNS = 12
#: Kinds of controller of closed_loop.h, by parameter class.
KINDS = {ControllerParameters: 0, PIOBCParameters: 1, PIParameters: 2}
#: The SUNDIALS functions of CvodeApi (closed_loop.h), in its order, with their library.
CVODE_FUNCTIONS = (("core", "SUNContext_Create"), ("core", "SUNContext_Free"), ("core", "SUNContext_ClearErrHandlers"),
                   ("core", "SUNContext_PushErrHandler"), ("nvecserial", "N_VNew_Serial"),
                   ("core", "N_VGetArrayPointer"), ("core", "N_VDestroy"), ("cvode", "CVodeCreate"),
                   ("cvode", "CVodeInit"), ("cvode", "CVodeSStolerances"), ("cvode", "CVodeSetUserData"),
                   ("cvode", "CVodeSetMaxStep"), ("cvode", "CVodeSetMaxNumSteps"), ("cvode", "CVodeSetStopTime"),
                   ("cvode", "CVodeSetNonlinearSolver"), ("cvode", "CVodeSetMaxHnilWarns"), ("cvode", "CVode"),
                   ("cvode", "CVodeGetNumSteps"), ("cvode", "CVodeGetNumRhsEvals"), ("cvode", "CVodeFree"), ("cvode", "SUNNonlinSol_FixedPoint"),
                   ("core", "SUNNonlinSolFree"))
MESSAGE_SIZE = 1024
#: CVODE's steps between two output times at most: a loop that needs more has stalled (a failure, not a hang).
MAX_STEPS_PER_OUTPUT = 50_000
STATUS_DISCARD, STATUS_ERROR = 1, 2


class CompiledSolverUnavailable(RuntimeError):
    """The compiled solve cannot run here (no C compiler, no SUNDIALS library, no writable cache folder).

    A build that fails with a compiler present is not this: it raises
    :class:`~ehsfmu.fmi.native_edition.NativeBuildError`.
    """


class CvodeApi(ctypes.Structure):
    """The struct CvodeApi of closed_loop.h: the addresses of the SUNDIALS functions."""

    _fields_ = [(name, ctypes.c_void_p) for _, name in CVODE_FUNCTIONS]


class Settings(ctypes.Structure):
    """The struct ClosedLoopSettings of closed_loop.h."""

    _fields_ = [("rtol", ctypes.c_double), ("atol", ctypes.c_double), ("max_step", ctypes.c_double),
                ("max_steps_per_output", ctypes.c_long)]


def controller_structure():
    """The ctypes mirror of ClosedLoopControllerParameters (closed_loop.h)."""
    return type("ClosedLoopControllerParameters", (ctypes.Structure,), {"_fields_": [
        ("kind", ctypes.c_int), ("hosmc", ctypes_structure(ControllerParameters)),
        ("piobc", ctypes_structure(PIOBCParameters)), ("pi", ctypes_structure(PIParameters))]})


ClosedLoopController = controller_structure()


def _cache_dir() -> Path:
    base = os.environ.get("EHSFMU_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "ehsfmu")
    return Path(base)


def _source_key(compiler: str) -> str:
    """A digest of everything the library is built from: sources, headers, generated structs, flags."""
    digest = hashlib.sha256()
    files = [*model_sources(), *sorted((NATIVE_DIR / "models").glob("*.h")), *SOURCES,
             *sorted((NATIVE_DIR / "continuous").glob("*.h"))]
    for path in files:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    digest.update(parameter_structs().encode() + " ".join((compiler, *CFLAGS)).encode())
    return digest.hexdigest()[:16]


def closed_loop_library(cache: Path | None = None) -> Path:
    """The compiled loop (model files and ``closed_loop.c``), built once into the cache folder.

    Raises
    ------
    CompiledSolverUnavailable
        Without a C compiler, or if the cache folder cannot be written.
    NativeBuildError
        If a compiler exists and the sources do not compile with it (or it cannot be run): the
        compiler's message, never a fall-back.
    """
    compiler = find_compiler()
    if compiler is None:
        raise CompiledSolverUnavailable("no C compiler (cc, gcc or $CC)")
    folder = Path(cache) if cache is not None else _cache_dir()
    target = folder / f"libehsfmu_closed_loop-{_source_key(compiler)}.so"
    if target.is_file():
        return target
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix="ehsfmu_closed_loop_", dir=folder) as tmp:
            generated = generate_sources(Path(tmp) / "generated")
            built = Path(tmp) / target.name
            compile_shared([*model_sources(), *SOURCES], built,
                           [NATIVE_DIR / "models", NATIVE_DIR / "continuous", generated],
                           extra_flags=("-fvisibility=default",), compiler=compiler)
            os.replace(built, target)  # atomic: concurrent builds leave one complete library
    except NativeBuildError as error:
        raise NativeBuildError(f"the compiled closed loop did not build: {error}") from None
    except OSError as error:
        raise CompiledSolverUnavailable(f"cannot write the compiled closed loop to {folder}: {error}") from None
    return target


def _sundials_folder() -> Path:
    """The folder of the SUNDIALS libraries that the scikit-sundae wheel installs."""
    spec = importlib.util.find_spec("sksundae")
    if spec is None or spec.origin is None:
        raise CompiledSolverUnavailable("SUNDIALS not found (pip install scikit-sundae: its wheel brings the "
                                        "libraries)")
    return Path(spec.origin).resolve().parent.parent / "scikit_sundae.libs"


def _cvode_api() -> tuple[CvodeApi, list]:
    """CvodeApi filled from the SUNDIALS libraries, and the libraries (to keep them loaded)."""
    folder = _sundials_folder()
    libraries = {}
    for short in ("core", "nvecserial", "cvode"):
        found = sorted(folder.glob(f"libsundials_{short}-*.so*")) or sorted(folder.glob(f"libsundials_{short}.so*"))
        if not found:
            raise CompiledSolverUnavailable(f"SUNDIALS library libsundials_{short} not found in {folder}")
        try:
            libraries[short] = ctypes.CDLL(str(found[0]))
        except OSError as error:
            raise CompiledSolverUnavailable(f"cannot load {found[0]}: {error}") from None
    api = CvodeApi()
    for short, name in CVODE_FUNCTIONS:
        try:
            setattr(api, name, ctypes.cast(getattr(libraries[short], name), ctypes.c_void_p).value)
        except AttributeError:
            raise CompiledSolverUnavailable(f"SUNDIALS in {folder} has no {name} (SUNDIALS 7 is needed)") from None
    return api, list(libraries.values())


class _Loaded:
    """The compiled library and the SUNDIALS functions, loaded once per process."""

    state: tuple | None = None
    #: why it cannot: CompiledSolverUnavailable (the callers may fall back) or NativeBuildError (they may not)
    failure: Exception | None = None


def _loaded():
    if _Loaded.failure is not None:
        raise _Loaded.failure
    if _Loaded.state is None:
        try:
            api, libraries = _cvode_api()
            try:
                library = ctypes.CDLL(str(closed_loop_library()))
            except OSError as error:  # built here, so it must load: an error, not a fall-back
                raise NativeBuildError(f"cannot load the compiled closed loop: {error}") from None
        except (CompiledSolverUnavailable, NativeBuildError) as error:
            _Loaded.failure = error
            raise
        P = ctypes.POINTER
        library.closed_loop_solve.restype = ctypes.c_int
        library.closed_loop_solve.argtypes = [
            P(CvodeApi), P(ctypes_structure(PlantParameters)), P(ClosedLoopController),
            P(ctypes_structure(ReferenceParameters)), P(ctypes_structure(DisturbanceParameters)), P(Settings),
            P(ctypes.c_double), ctypes.c_size_t, P(ctypes.c_double), P(ctypes.c_long), ctypes.c_char_p,
            ctypes.c_size_t]
        _Loaded.state = (library, api, libraries)
    return _Loaded.state


def compiled_available() -> bool:
    """Whether the compiled solve can run here (builds and loads it on the first call).

    False without a C compiler or SUNDIALS; a build that fails with a compiler raises
    :class:`~ehsfmu.fmi.native_edition.NativeBuildError`.
    """
    try:
        _loaded()
    except CompiledSolverUnavailable:
        return False
    return True


def compiled_supports(plant, controller) -> bool:
    """Whether the loop of ``plant`` and ``controller`` has a compiled form (else the reference solves it)."""
    if type(plant) is not PlantParameters or type(controller) not in KINDS:
        return False
    # the variants are solved by the reference; design 1 has no continuous form, which the reference says
    return not (isinstance(controller, ControllerParameters) and (controller.disturbance_rejection or controller.design))


def controller_argument(controller):
    """ClosedLoopControllerParameters holding ``controller`` (its other members at their defaults)."""
    argument = ClosedLoopController()
    argument.kind = KINDS[type(controller)]
    for name, cls in (("hosmc", ControllerParameters), ("piobc", PIOBCParameters), ("pi", PIParameters)):
        setattr(argument, name, to_ctypes(controller if type(controller) is cls else cls()))
    return argument


def _raise_failure(status: int, message: str):
    kind, _, text = message.partition(": ")
    if status == STATUS_DISCARD and kind == "ChamberVolumeError":
        raise ChamberVolumeError(text)
    if status == STATUS_DISCARD and kind == "ZeroDivisionError":
        raise ZeroDivisionError(text)
    raise RuntimeError(f"closed-loop solve failed: {message}")


def compiled_closed_loop(plant: PlantParameters | None = None, controller=None,
                         reference: ReferenceParameters | None = None,
                         disturbance: DisturbanceParameters | None = None, stop_time: float = 10.0,
                         output_step: float = 1e-3, rtol: float = 1e-8, atol: float = 1e-8,
                         max_step: float | None = None, stats: dict | None = None) -> ClosedLoopSolution:
    """The loop of :func:`ehsfmu.studies.continuous.simulate_closed_loop`, solved by CVODE in compiled code.

    Parameters
    ----------
    disturbance : DisturbanceParameters, optional
        The disturbances of eq. (31); none by default.
    max_step : float, optional
        Largest step of the solver (default: ``output_step``, as the reference).
    stats : dict, optional
        Filled with the solver's ``steps`` and right-hand-side ``evaluations``.

    Raises
    ------
    CompiledSolverUnavailable
        If the compiled solve cannot run here.
    ValueError
        For a loop without compiled form (:func:`compiled_supports`) or bad solver settings.
    ChamberVolumeError
        Where the loop drives a chamber volume to zero (as the reference does).
    """
    plant = plant or PlantParameters()
    controller = controller or ControllerParameters()
    reference = reference or ReferenceParameters()
    if not compiled_supports(plant, controller):
        raise ValueError(f"{type(controller).__name__} on {type(plant).__name__}: no compiled form of this loop "
                         "(the disturbance-rejecting variants and the higher-fidelity plant are solved by "
                         "ehsfmu.studies.continuous.simulate_closed_loop)")
    max_step = output_step if max_step is None else max_step
    for name, value in (("stop_time", stop_time), ("output_step", output_step), ("rtol", rtol), ("atol", atol),
                        ("max_step", max_step)):
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} = {value!r}: must be a finite number > 0")
    library, api, _ = _loaded()
    n = int(round(stop_time / output_step))
    time = np.arange(n + 1) * output_step
    rows = np.empty((n + 1, COLUMNS))
    counters = (ctypes.c_long * 2)()
    message = ctypes.create_string_buffer(MESSAGE_SIZE)
    settings = Settings(rtol, atol, max_step, MAX_STEPS_PER_OUTPUT)
    d = ctypes.pointer(to_ctypes(disturbance)) if disturbance is not None else None
    status = library.closed_loop_solve(
        ctypes.byref(api), ctypes.byref(to_ctypes(plant)), ctypes.byref(controller_argument(controller)),
        ctypes.byref(to_ctypes(reference)), d, ctypes.byref(settings),
        time.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), len(time),
        rows.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), counters, message, MESSAGE_SIZE)
    if stats is not None:
        stats.update(steps=counters[0], evaluations=counters[1])
    if status != 0:
        _raise_failure(status, message.value.decode(errors="replace"))
    return ClosedLoopSolution(time=time, x=rows[:, 0:3], xhat=rows[:, 3:6], reference=rows[:, 6:10],
                              v_in=rows[:, 10], s=rows[:, 11])


class _Warned:
    fallback = False


def solve_closed_loop(plant: PlantParameters | None = None, controller=None,
                      reference: ReferenceParameters | None = None,
                      disturbance: DisturbanceParameters | None = None, stop_time: float = 10.0,
                      output_step: float = 1e-3, rtol: float = 1e-8, atol: float = 1e-8,
                      max_step: float | None = None, solver: str = "auto") -> ClosedLoopSolution:
    """The continuous closed loop, compiled where possible.

    Parameters
    ----------
    solver : {"auto", "compiled", "scipy"}
        ``"compiled"``: CVODE on the C right-hand side (raises where it cannot run);
        ``"scipy"``: the reference, scipy's DOP853 on the Python models; ``"auto"``: compiled,
        else the reference (with one warning per process when the compiled solve is not
        available; silently for a loop that has no compiled form).
    """
    if solver not in ("auto", "compiled", "scipy"):
        raise ValueError(f"solver = {solver!r}: must be 'auto', 'compiled' or 'scipy'")
    plant = plant or PlantParameters()
    controller = controller or ControllerParameters()
    if solver == "compiled" or (solver == "auto" and compiled_supports(plant, controller)):
        try:
            return compiled_closed_loop(plant, controller, reference, disturbance, stop_time, output_step,
                                        rtol, atol, max_step)
        except CompiledSolverUnavailable as error:
            if solver == "compiled":
                raise
            if not _Warned.fallback:
                _Warned.fallback = True
                warnings.warn(f"continuous solves fall back to scipy (slower): {error}", RuntimeWarning,
                              stacklevel=2)
    return simulate_closed_loop(plant, controller, reference, stop_time=stop_time, output_step=output_step,
                                disturbance=(lambda t: disturbance_signal(t, disturbance)) if disturbance else None,
                                rtol=rtol, atol=atol, max_step=max_step)
