"""Tier 3: the prepared system (package read and FMUs instantiated once) against fresh master runs."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from ehsfmu.cosim.master import CoSimulation, CoSimulationError, ParameterError
from ehsfmu.cosim.prepared import InitializationError, PreparedSystem

pytestmark = pytest.mark.fmu

#: Parameter sets run one after the other on one prepared system (each differs from the last).
PARAMETER_SETS = ({}, {"controller.eps": 0.005}, {"controller.disturbance_rejection": 1,
                                                   "controller.saturate_output": True},
                  {"controller.Gamma": 100.0, "reference.omega": 5.0}, {})


def _fresh(ssp, scenario, parameters, **grid):
    with CoSimulation(ssp, scenario, parameters) as cosim:
        return cosim.run(**grid)


def _identical(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.fixture(scope="module")
def fmi3_ssp(built):
    path = built / "ssp" / "fmi3" / "EHSForceControl.ssp"
    if not path.is_file():
        pytest.skip("the FMI 3.0 edition was not built (no C compiler)")
    return path


@pytest.mark.parametrize("edition", ["native", "fmi3"])
def test_runs_in_a_row_equal_fresh_runs_bit_for_bit(edition, native_ssp, fmi3_ssp):
    ssp = native_ssp if edition == "native" else fmi3_ssp
    with PreparedSystem(ssp, "fig3") as system:
        for parameters in PARAMETER_SETS:
            prepared = system.run(parameters=parameters, step=1e-4, stop=0.5)
            assert _identical(prepared, _fresh(ssp, "fig3", parameters, step=1e-4, stop=0.5)), parameters


def test_the_jacobi_algorithm_and_an_output_interval_equal_fresh_runs(native_ssp):
    with PreparedSystem(native_ssp, "fig3") as system:
        system.run(stop=0.2)
        prepared = system.run(parameters={"controller.eps": 0.02}, stop=0.3, algorithm="jacobi",
                              output_interval=1e-3)
    fresh = _fresh(native_ssp, "fig3", {"controller.eps": 0.02}, stop=0.3, algorithm="jacobi", output_interval=1e-3)
    assert len(prepared) == 301 and _identical(prepared, fresh)


def test_the_python_step_loop_equals_fresh_runs(native_ssp, monkeypatch):
    with PreparedSystem(native_ssp, "fig3") as system:
        monkeypatch.setattr(system, "compiled", False)
        first = system.run(parameters={"controller.eps": 0.02}, stop=0.2)
        second = system.run(stop=0.2)
    assert _identical(first, _fresh(native_ssp, "fig3", {"controller.eps": 0.02}, stop=0.2))
    assert _identical(second, _fresh(native_ssp, "fig3", {}, stop=0.2))


def test_a_run_after_a_failure_equals_a_fresh_run(native_ssp):
    failing = {"reference.offset": 2e4}  # beyond the chamber singularity: the plant fails mid-run
    with PreparedSystem(native_ssp, "fig3") as system:
        system.run(stop=0.2)
        with pytest.raises(CoSimulationError) as failure:
            system.run(parameters=failing, stop=0.5)
        assert not isinstance(failure.value, ParameterError)
        assert failure.value.component == "plant" and 0.0 < failure.value.time < 0.5
        fresh_failure = pytest.raises(CoSimulationError, _fresh, native_ssp, "fig3", failing, stop=0.5)
        assert _identical(failure.value.result, fresh_failure.value.result)
        after = system.run(parameters={"controller.eps": 0.02}, stop=0.3)
    assert _identical(after, _fresh(native_ssp, "fig3", {"controller.eps": 0.02}, stop=0.3))


def test_a_value_the_fmu_refuses_is_an_initialization_error_and_the_next_run_is_clean(native_ssp):
    with PreparedSystem(native_ssp, "fig3") as system:
        with pytest.raises(InitializationError, match=r"eps = -1.0 is invalid: allowed range > 0") as refused:
            system.run(parameters={"controller.eps": -1.0}, stop=0.2)
        assert isinstance(refused.value, ParameterError) and isinstance(refused.value, CoSimulationError)
        assert refused.value.component == "controller" and len(refused.value.result) == 0
        after = system.run(stop=0.2)
    assert _identical(after, _fresh(native_ssp, "fig3", {}, stop=0.2))


@pytest.mark.parametrize("parameters, message", [
    ({"controller.epsilon": 0.01}, r"controller has no parameter or input 'epsilon'"),
    ({"valve.eps": 0.01}, r"no component 'valve'"),
    ({"eps": 0.01}, r"expected component.variable"),
    ({"controller.disturbance_rejection": 1.5}, r"disturbance_rejection = 1.5 is not a valid Integer"),
    ({"controller.saturate_output": 2}, r"saturate_output = 2 is not a valid Boolean"),
    ({"controller.eps": "small"}, r"eps = 'small' is not a valid Real"),
    ({"controller.eps": float("nan")}, r"eps = nan is invalid"),
])
def test_bad_parameters_fail_before_any_fmu_call(native_ssp, parameters, message):
    with PreparedSystem(native_ssp, "fig3") as system:
        system.run(stop=0.1)
        instances = system._shared.instances
        with pytest.raises(ParameterError, match=message) as error:
            system.run(parameters=parameters, stop=0.1)
        assert not isinstance(error.value, CoSimulationError)
        assert system._shared.instances is instances  # nothing was freed: no FMU was touched


def test_values_take_the_variables_fmi_type(native_ssp):
    with PreparedSystem(native_ssp, "fig3") as system:
        as_numbers = system.run(parameters={"controller.disturbance_rejection": 1.0,
                                            "controller.saturate_output": 1}, stop=0.2)
        as_text = system.run(parameters={"controller.disturbance_rejection": "1",
                                         "controller.saturate_output": "true"}, stop=0.2)
    assert _identical(as_numbers, as_text)
    assert _identical(as_numbers, _fresh(native_ssp, "fig3", {"controller.disturbance_rejection": 1,
                                                              "controller.saturate_output": True}, stop=0.2))


def test_tunables_describe_every_parameter_with_the_scenarios_value(native_ssp):
    with PreparedSystem(native_ssp, "uncertain") as system:
        tunables = {t.key: t for t in system.tunables}
        with CoSimulation(native_ssp, "uncertain") as cosim:
            described = {f"{c}.{v.name}" for c, (_, _, variables) in cosim._model_descriptions.items()
                         for v in variables.values() if v.causality in ("parameter", "input")}
            bound = {f"{c}.{n}": value for c, values in cosim._assignments.items() for n, (_, value) in values.items()}
    assert set(tunables) == described
    eps = tunables["controller.eps"]
    assert (eps.component, eps.name, eps.type, eps.causality, eps.unit) == ("controller", "eps", "Real", "parameter", "s")
    assert isinstance(eps.start, float) and eps.description
    assert tunables["controller.disturbance_rejection"].type == "Integer"
    assert tunables["controller.saturate_output"].type == "Boolean"
    assert tunables["controller.saturate_output"].start is False
    assert bound and all(tunables[key].value == value for key, value in bound.items())
    assert any(tunables[key].value != tunables[key].start for key in bound)


def test_other_scenarios_share_the_instances_and_equal_fresh_runs(native_ssp):
    with PreparedSystem(native_ssp, "fig3") as system:
        fig6 = system.scenario("fig6")
        assert fig6.scenario("fig6") is fig6 and system.scenario("fig3") is system
        a = fig6.run(stop=0.3)
        b = system.run(stop=0.3)
        c = fig6.run(parameters={"controller.eps": 0.02}, stop=0.3)
        assert fig6._shared.instances is system._shared.instances
    assert _identical(a, _fresh(native_ssp, "fig6", {}, stop=0.3))
    assert _identical(b, _fresh(native_ssp, "fig3", {}, stop=0.3))
    assert _identical(c, _fresh(native_ssp, "fig6", {"controller.eps": 0.02}, stop=0.3))


def test_stream_writes_the_text_of_a_fresh_stream(native_ssp, tmp_path):
    with PreparedSystem(native_ssp, "fig3") as system:
        system.run(stop=0.1)
        sink = system.stream(tmp_path / "prepared.csv", parameters={"controller.eps": 0.02}, stop=0.3)
    with CoSimulation(native_ssp, "fig3", {"controller.eps": 0.02}) as cosim:
        cosim.stream(tmp_path / "fresh.csv", stop=0.3)
    assert sink.rows == 3001
    assert (tmp_path / "prepared.csv").read_bytes() == (tmp_path / "fresh.csv").read_bytes()


def test_runs_from_threads_are_serialised(native_ssp):
    results = {}
    with PreparedSystem(native_ssp, "fig3") as system:
        def run(eps):
            results[eps] = system.run(parameters={"controller.eps": eps}, stop=0.2)

        threads = [threading.Thread(target=run, args=(eps,)) for eps in (0.02, 0.01, 0.005)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    for eps, result in results.items():
        assert _identical(result, _fresh(native_ssp, "fig3", {"controller.eps": eps}, stop=0.2))


def test_a_closed_system_refuses_runs(native_ssp):
    system = PreparedSystem(native_ssp, "fig3")
    system.close()
    with pytest.raises(ValueError, match="closed"):
        system.run(stop=0.1)


def test_the_pythonfmu_package_resets_to_the_same_rows(ssp):
    with PreparedSystem(ssp, "fig3") as system:
        runs = [system.run(parameters=parameters, stop=0.05) for parameters in ({"controller.eps": 0.02}, {})]
    assert _identical(runs[0], _fresh(ssp, "fig3", {"controller.eps": 0.02}, stop=0.05))
    assert _identical(runs[1], _fresh(ssp, "fig3", {}, stop=0.05))


def test_prepared_system_is_importable_from_the_package():
    import ehsfmu

    assert ehsfmu.PreparedSystem is PreparedSystem


def test_the_documented_example_runs(native_ssp, root, tmp_path, monkeypatch, capsys):
    text = (root / "docs" / "co-simulation.md").read_text()
    section = text[text.index("## The prepared system"):]
    code = section[section.index("```python\n") + len("```python\n"):section.index("```\n", section.index("```python"))]
    monkeypatch.chdir(tmp_path)
    exec(compile(code.replace("ssp/native/EHSForceControl.ssp", str(native_ssp)), "co-simulation.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("['controller.") and len(printed) == 4
    errors = [float(line.split()[1]) for line in printed[1:]]
    assert errors[1] == pytest.approx(3.0948, abs=1e-3) and errors[0] != errors[1] != errors[2]
    assert (tmp_path / "run.csv").stat().st_size > 0


def test_a_loaded_system_leaves_no_copy_of_its_fmus_behind_closed_or_not(native_ssp, tmp_path, monkeypatch):
    # a worker's prepared package is never closed and exit_process skips what is left: the copies must
    # be gone once the system is loaded
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    system = PreparedSystem(native_ssp, "fig3")
    system.run(stop=0.01)
    assert not list(tmp_path.glob("ehsfmu_cosim_*/*")), "the FMU copies of a loaded system are still on disk"
    system.close()
