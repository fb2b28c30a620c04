"""The compiled continuous closed loop (ehsfmu.studies.continuous_compiled) against the scipy reference.

Tier 1: the C right-hand side, initial state and output row against the Python loop of
ehsfmu.studies.continuous, bit for bit. Tier 2: the CVODE solve against scipy's DOP853 on the
Python models, to the solvers' tolerance, and the fallback. Tier 3: every continuous solve of
``ehsfmu figures`` on the built packages.
"""
from __future__ import annotations

import ctypes
import math
import shutil
import warnings
from dataclasses import replace

import numpy as np
import pytest

from ehsfmu.fmi import native_edition
from ehsfmu.fmi.native_edition import NativeBuildError, ctypes_structure, to_ctypes
from ehsfmu.models.control import HOSMC
from ehsfmu.models.disturbance import disturbance_signal
from ehsfmu.models.interfaces import failure_message
from ehsfmu.models.parameters import (ControllerParameters, DisturbanceParameters, PIOBCParameters, PIParameters,
                                      PlantParameters, ReferenceParameters)
from ehsfmu.models.plant import ChamberVolumeError
from ehsfmu.studies import continuous_compiled as compiled
from ehsfmu.studies.continuous import closed_loop_rhs, simulate_closed_loop
from ehsfmu.studies.controllers import kind_of_parameters

D = ctypes.c_double
P = ctypes.POINTER
MESSAGE_SIZE = 1024

#: Loops with a compiled form: (controller, plant, disturbance) and a name.
#: Sign switching chatters from about 0.015 s on, where an explicit solver's steps shrink to
#: nothing (scipy needs minutes for 0.03 s): its states come from the smooth law's trajectory
#: (the switching term sees both signs of s there) and its solves are compared before 0.015 s.
LOOPS = {
    "HOSMC, observer (8)": (ControllerParameters(), PlantParameters(), None),
    "HOSMC, observer (34), uncertain": (ControllerParameters(observer=1), PlantParameters(), DisturbanceParameters()),
    "HOSMC, valve limit": (ControllerParameters(saturate_output=True), PlantParameters(saturate_valve=True), None),
    "HOSMC, sign switching": (ControllerParameters(switching=1, switching_gain=5e6), PlantParameters(), None),
    "PIOBC": (PIOBCParameters(), PlantParameters(), None),
    "PI": (PIParameters(), PlantParameters(), DisturbanceParameters()),
}


def _require_compiled_solve():
    """Skips only where the compiled solve cannot exist (no C compiler, no SUNDIALS); a failed build raises."""
    if not compiled.compiled_available():  # raises NativeBuildError where a compiler fails to build it
        try:
            compiled._loaded()
        except compiled.CompiledSolverUnavailable as error:
            pytest.skip(f"the compiled closed loop is not available here: {error}")


@pytest.fixture(scope="module")
def loop_library(tmp_path_factory):
    """The compiled loop with its functions' prototypes (skips without a compiler or SUNDIALS)."""
    _require_compiled_solve()
    library = ctypes.CDLL(str(compiled.closed_loop_library(tmp_path_factory.mktemp("closed_loop"))))
    common = [P(ctypes_structure(PlantParameters)), P(compiled.ClosedLoopController)]
    library.closed_loop_rhs.argtypes = [D, P(D), *common, P(ctypes_structure(ReferenceParameters)),
                                        P(ctypes_structure(DisturbanceParameters)), P(D), ctypes.c_char_p,
                                        ctypes.c_size_t]
    library.closed_loop_initial_state.argtypes = [*common, P(D), P(ctypes.c_int), ctypes.c_char_p, ctypes.c_size_t]
    library.closed_loop_output.argtypes = [D, P(D), *common, P(ctypes_structure(ReferenceParameters)), P(D),
                                           ctypes.c_char_p, ctypes.c_size_t]
    for name in ("closed_loop_rhs", "closed_loop_initial_state", "closed_loop_output"):
        getattr(library, name).restype = ctypes.c_int
    return library


def _bits(values) -> list[bytes]:
    return [np.float64(v).tobytes() for v in values]


def _c_rhs(library, t, state, plant, controller, disturbance):
    derivative, message = (D * len(state))(), ctypes.create_string_buffer(MESSAGE_SIZE)
    status = library.closed_loop_rhs(t, (D * len(state))(*state), to_ctypes(plant),
                                     compiled.controller_argument(controller), to_ctypes(ReferenceParameters()),
                                     to_ctypes(disturbance) if disturbance else None, derivative, message,
                                     MESSAGE_SIZE)
    return status, list(derivative), message.value.decode()


def _trajectory_states(controller, plant, disturbance, rng):
    """States on the reference trajectory of the loop (0-0.3 s), each also perturbed by a few per cent."""
    smooth = replace(controller, switching=0) if isinstance(controller, ControllerParameters) else controller
    solution = simulate_closed_loop(plant, smooth, stop_time=0.3, output_step=0.01,
                                    disturbance=(lambda t: disturbance_signal(t, disturbance)) if disturbance else None)
    model = kind_of_parameters(controller).model(controller)
    _, initial = closed_loop_rhs(plant, controller, ReferenceParameters(), model=model)
    n = len(initial) - 3
    internal = np.array([model.continuous_state()] * len(solution.time), dtype=float)
    if isinstance(controller, ControllerParameters) and controller.observer == 0:
        internal = solution.xhat
    elif isinstance(controller, PIOBCParameters):
        internal = np.column_stack([solution.xhat, rng.normal(0.0, 1.0, len(solution.time))])
    elif isinstance(controller, PIParameters):
        internal = rng.normal(0.0, 3.0, (len(solution.time), 1))
    else:
        internal = internal + rng.normal(0.0, 1.0, internal.shape) * np.maximum(np.abs(internal), 1.0)
    states = np.column_stack([solution.x, internal[:, :n]])
    return solution.time, np.vstack([states, states * (1.0 + rng.uniform(-0.05, 0.05, states.shape))])


@pytest.mark.parametrize("name", LOOPS)
def test_c_right_hand_side_is_the_python_loop_bit_for_bit(loop_library, name):
    controller, plant, disturbance = LOOPS[name]
    rng = np.random.default_rng(23)
    python_rhs, _ = closed_loop_rhs(plant, controller, ReferenceParameters(),
                                    (lambda t: disturbance_signal(t, disturbance)) if disturbance else None)
    times, states = _trajectory_states(controller, plant, disturbance, rng)
    times = np.concatenate([times, times + 0.123])
    failures = 0
    for t, state in zip(times, states):
        state = tuple(map(float, state))
        status, derivative, message = _c_rhs(loop_library, t, state, plant, controller, disturbance)
        try:
            expected = python_rhs(t, state)
        except ArithmeticError as error:  # a perturbed state outside the model's domain: the same failure
            failures += 1
            assert (status, message) == (compiled.STATUS_DISCARD, failure_message(error))
            continue
        assert status == 0, message
        assert _bits(derivative) == _bits(expected), (t, state)
    assert failures < len(times) // 4


@pytest.mark.parametrize("name", LOOPS)
def test_c_initial_state_and_output_rows_are_the_python_loop(loop_library, name):
    controller, plant, disturbance = LOOPS[name]
    plant = replace(plant, L0=0.004, P1_0=2e5)
    controller = replace(controller, **({"xhat1_0": 100.0, "xhat2_0": -20.0, "xhat3_0": 90.0}
                                        if not isinstance(controller, PIParameters) else {}))
    model = kind_of_parameters(controller).model(controller)
    _, initial = closed_loop_rhs(plant, controller, ReferenceParameters(), model=model)
    state, count, message = (D * 7)(), ctypes.c_int(), ctypes.create_string_buffer(MESSAGE_SIZE)
    assert loop_library.closed_loop_initial_state(to_ctypes(plant), compiled.controller_argument(controller), state,
                                                  ctypes.byref(count), message, MESSAGE_SIZE) == 0
    assert count.value == len(initial)
    assert _bits(state[:count.value]) == _bits(initial)

    # states of the loop as given (the offsets above drive PIOBC into the chamber singularity)
    for t, values in zip(*_trajectory_states(*LOOPS[name], np.random.default_rng(5))):
        row = (D * compiled.COLUMNS)()
        assert loop_library.closed_loop_output(t, (D * len(values))(*values), to_ctypes(plant),
                                               compiled.controller_argument(controller),
                                               to_ctypes(ReferenceParameters()), row, message, MESSAGE_SIZE) == 0
        from ehsfmu.models.reference import reference_signal
        reference = reference_signal(t, ReferenceParameters())
        v_in, aux = model.continuous_output(tuple(values[3:]), values[0], reference)
        surface = model.continuous_surface(aux) if isinstance(model, HOSMC) else math.nan
        expected = [*values[:3], *model.continuous_estimate(tuple(values[3:])), *reference, v_in, surface]
        assert _bits(row) == _bits(expected), t


def test_c_right_hand_side_fails_with_the_python_message_where_a_chamber_volume_vanishes(loop_library):
    plant, controller = PlantParameters(), ControllerParameters()
    state = (1.6e4, 0.0, 1.6e4, 0.0, 0.0, 0.0)  # beyond the force at which the rod-side volume vanishes
    python_rhs, _ = closed_loop_rhs(plant, controller, ReferenceParameters())
    with pytest.raises(ChamberVolumeError) as raised:
        python_rhs(0.0, state)
    status, _, message = _c_rhs(loop_library, 0.0, state, plant, controller, None)
    assert status == compiled.STATUS_DISCARD
    assert message == failure_message(raised.value)


def _relative_difference(a, b) -> float:
    """Largest difference of two solutions over x, xhat and Vin, per column relative to its largest value."""
    worst = 0.0
    for name in ("x", "xhat", "v_in"):
        left, right = np.atleast_2d(getattr(a, name).T).T, np.atleast_2d(getattr(b, name).T).T
        for column in range(left.shape[1]):
            if np.all(np.isnan(right[:, column])):
                assert np.all(np.isnan(left[:, column]))
                continue
            scale = np.max(np.abs(right[:, column]))
            worst = max(worst, np.max(np.abs(left[:, column] - right[:, column])) / scale)
    return worst


@pytest.mark.parametrize("name", LOOPS)
def test_compiled_solve_matches_the_scipy_reference_to_the_solver_tolerance(loop_library, name):
    controller, plant, disturbance = LOOPS[name]
    settings = dict(stop_time=0.012 if "sign switching" in name else 0.4, output_step=1e-3)
    solved = compiled.compiled_closed_loop(plant, controller, None, disturbance, **settings)
    reference = simulate_closed_loop(plant, controller, None, disturbance=(
        (lambda t: disturbance_signal(t, disturbance)) if disturbance else None), **settings)
    assert np.array_equal(solved.time, reference.time)
    assert np.array_equal(solved.reference, reference.reference)
    # both control the local error to rtol = atol = 1e-8; their global errors stay within 1e-5 of the scale
    assert _relative_difference(solved, reference) < 1e-5


def test_the_two_solves_converge_to_each_other_as_the_tolerance_shrinks(loop_library):
    differences = []
    for tolerance in (1e-7, 1e-10):
        settings = dict(stop_time=0.5, output_step=1e-3, rtol=tolerance, atol=tolerance)
        differences.append(_relative_difference(compiled.compiled_closed_loop(**settings),
                                                simulate_closed_loop(**settings)))
    assert differences[1] < differences[0] / 50.0
    assert differences[1] < 1e-8


def test_compiled_solve_reports_its_steps_and_samples_every_output_step(loop_library):
    stats = {}
    solution = compiled.compiled_closed_loop(stop_time=0.2, output_step=1e-4, max_step=1e-3, stats=stats)
    assert len(solution.time) == 2001
    assert solution.time[-1] == 2000 * 1e-4
    assert 200 <= stats["steps"] < 2000  # the largest step bounds them from below, the error control above
    assert stats["evaluations"] >= stats["steps"]


@pytest.mark.parametrize("name, value", [("stop_time", -1.0), ("output_step", 0.0), ("rtol", math.nan),
                                         ("max_step", math.inf)])
def test_compiled_solve_rejects_bad_settings_with_one_clear_error(loop_library, name, value):
    with pytest.raises(ValueError, match=f"^{name} = .*must be a finite number > 0"):
        compiled.compiled_closed_loop(**{name: value})


def test_a_failing_solve_raises_with_the_solvers_message(loop_library):
    unstable = PIParameters(Kp=50.0, saturate_output=False)
    with pytest.raises(RuntimeError, match=r"^closed-loop solve failed: CVODE CVode .*At t = "):
        compiled.compiled_closed_loop(controller=unstable, stop_time=0.01)


def test_loops_without_compiled_form_are_solved_by_the_reference():
    robust = ControllerParameters(disturbance_rejection=1)
    assert not compiled.compiled_supports(PlantParameters(), robust)
    with pytest.raises(ValueError, match="no compiled form"):
        compiled.compiled_closed_loop(controller=robust, stop_time=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        solved = compiled.solve_closed_loop(controller=robust, stop_time=0.05)
    reference = simulate_closed_loop(controller=robust, stop_time=0.05)
    assert np.array_equal(solved.x, reference.x)


@pytest.fixture
def unavailable(monkeypatch):
    """The compiled solve reported unavailable, as without a C compiler."""
    monkeypatch.setattr(compiled._Loaded, "state", None)
    monkeypatch.setattr(compiled._Loaded, "failure", compiled.CompiledSolverUnavailable("no C compiler (cc, gcc or $CC)"))
    monkeypatch.setattr(compiled._Warned, "fallback", False)


def test_without_the_compiled_solve_figures_fall_back_to_scipy_with_one_warning(unavailable):
    with pytest.warns(RuntimeWarning, match="fall back to scipy.*no C compiler"):
        first = compiled.solve_closed_loop(stop_time=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        second = compiled.solve_closed_loop(controller=PIParameters(), stop_time=0.05)
    assert np.array_equal(first.x, simulate_closed_loop(stop_time=0.05).x)
    assert np.array_equal(second.x, simulate_closed_loop(controller=PIParameters(), stop_time=0.05).x)
    with pytest.raises(compiled.CompiledSolverUnavailable):
        compiled.solve_closed_loop(stop_time=0.05, solver="compiled")
    with pytest.raises(ValueError, match="solver = 'fast'"):
        compiled.solve_closed_loop(solver="fast")


def test_no_compiler_and_no_sundials_are_reported_as_unavailable(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(native_edition.shutil, "which", lambda name, *args, **kwargs: None)
    with pytest.raises(compiled.CompiledSolverUnavailable, match="no C compiler"):
        compiled.closed_loop_library(tmp_path / "cache")
    monkeypatch.undo()
    real_find_spec = compiled.importlib.util.find_spec
    monkeypatch.setattr(compiled.importlib.util, "find_spec",
                        lambda name, *a: None if name == "sksundae" else real_find_spec(name, *a))
    with pytest.raises(compiled.CompiledSolverUnavailable, match="pip install scikit-sundae"):
        compiled._cvode_api()


def test_a_cc_that_cannot_be_run_is_a_build_error_not_unavailable(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(NativeBuildError, match="did not build.*no-such-cc"):
        compiled.closed_loop_library(tmp_path / "cache")


@pytest.fixture
def broken_loop(monkeypatch, tmp_path):
    """closed_loop.c with an ``#error`` at its end (a copy), the process's loaded library forgotten."""
    copy = tmp_path / "closed_loop.c"
    shutil.copy(compiled.SOURCES[0], copy)
    copy.write_text(copy.read_text() + "\n#error closed loop broken on purpose\n")
    monkeypatch.setattr(compiled, "SOURCES", (copy,))
    monkeypatch.setenv("EHSFMU_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled._Loaded, "state", None)
    monkeypatch.setattr(compiled._Loaded, "failure", None)
    monkeypatch.setattr(compiled._Warned, "fallback", False)
    return copy


@pytest.mark.skipif(native_edition.find_compiler() is None, reason="no C compiler")
def test_a_loop_that_does_not_compile_is_an_error_with_the_compilers_message_not_a_fallback(broken_loop):
    with pytest.raises(NativeBuildError, match="closed loop broken on purpose") as raised:
        compiled.closed_loop_library()
    assert "did not build" in str(raised.value) and str(broken_loop) in str(raised.value)
    with pytest.raises(NativeBuildError, match="closed loop broken on purpose"):
        compiled.compiled_available()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "fall back to scipy" warning: the error itself
        with pytest.raises(NativeBuildError, match="closed loop broken on purpose"):
            compiled.solve_closed_loop(stop_time=0.05)


def test_the_library_is_built_once_per_set_of_sources(loop_library, tmp_path):
    first = compiled.closed_loop_library(tmp_path)
    built_at = first.stat().st_mtime_ns
    assert compiled.closed_loop_library(tmp_path) == first
    assert first.stat().st_mtime_ns == built_at
    assert [p.name for p in tmp_path.iterdir()] == [first.name]  # no build folder left behind


@pytest.mark.fmu
def test_every_continuous_solve_of_the_figures_matches_the_reference(native_ssp):
    """All continuous solves of ``ehsfmu figures`` (1 s of each; the benchmark runs the full 10 s)."""
    from ehsfmu.studies.figures import CONTINUOUS_MAX_STEP, figure_jobs
    from ehsfmu.studies.scenarios import scenario_parameters

    _require_compiled_solve()
    jobs = {name: job for name, job in figure_jobs(native_ssp, 1e-4, 1.0).items() if job.kind == "continuous"}
    assert len(jobs) == 12
    for name, job in jobs.items():
        plant, controller, reference, disturbance = scenario_parameters(job.package, job.scenario,
                                                                        job.parameters or None)
        assert compiled.compiled_supports(plant, controller), name
        settings = dict(stop_time=1.0, output_step=1e-4, max_step=CONTINUOUS_MAX_STEP)
        solved = compiled.compiled_closed_loop(plant, controller, reference, disturbance, **settings)
        expected = simulate_closed_loop(plant, controller, reference,
                                        disturbance=lambda t: disturbance_signal(t, disturbance), **settings)
        assert _relative_difference(solved, expected) < 2e-5, name
