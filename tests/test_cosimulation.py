"""Tier 3: the built FMUs through fmpy, the SSP package, the master and the CLI."""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS, PACKAGE, runtime_files
from ehsfmu.studies.continuous import simulate_closed_loop
from ehsfmu.studies.continuous_compiled import solve_closed_loop
from ehsfmu.cosim.master import CoSimulation, CoSimulationError, ParameterError, gauss_seidel_order, simulate_ssp
from ehsfmu.studies.metrics import total_variation
from ehsfmu.models.parameters import PlantParameters
from ehsfmu.models.plant import Plant
from ehsfmu.models.reference import sine_reference
from ehsfmu.studies.scenarios import scenario_parameters
from ehsfmu.cosim.ssp import SspError, read_ssp

pytestmark = pytest.mark.fmu


def _max_error(result, start=2.0):
    steady = result["time"] >= start
    return np.abs(result["reference.F_ref"] - result["plant.F"])[steady].max()


@pytest.fixture(scope="module")
def fig3_runs(native_ssp):
    """Claims about the models run on the native edition (proven equal to the pythonfmu one)."""
    return {h: simulate_ssp(native_ssp, "fig3", step=h, stop=5.0) for h in (1e-4, 5e-5)}


# --- FMUs -----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", FMU_SCRIPTS)
def test_fmu_validates_with_no_problems(built, name):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(built / "fmus" / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", FMU_SCRIPTS)
def test_fmu_embeds_only_the_runtime_modules(built, name):
    with zipfile.ZipFile(built / "fmus" / f"{name}.fmu") as archive:
        embedded = {n[len("resources/"):] for n in archive.namelist()
                    if n.startswith("resources/ehsfmu/") and n.endswith(".py")}
        description = archive.read("modelDescription.xml").decode()
    assert embedded == {f"ehsfmu/{f.relative_to(PACKAGE).as_posix()}" for f in runtime_files()}
    assert "ehsfmu/models/plant.py" in embedded and "ehsfmu/cosim/master.py" not in embedded
    assert 'needsExecutionTool="false"' in description


def test_reference_fmu_through_fmpy_simulate(built):
    from fmpy import simulate_fmu

    result = simulate_fmu(str(built / "fmus" / "ForceReference.fmu"), stop_time=1.0, step_size=0.01,
                          output_interval=0.01, start_values={"offset": 1000.0, "amplitude": 300.0,
                                                              "omega": 5.0})
    expected = np.array([sine_reference(t, 1000.0, 300.0, 5.0) for t in result["time"]])
    for j, name in enumerate(("F_ref", "dF_ref", "d2F_ref", "d3F_ref")):
        np.testing.assert_array_equal(result[name], expected[:, j], err_msg=name)  # the same Python model


def test_plant_fmu_through_fmpy_equals_the_pure_model(built):
    from fmpy import simulate_fmu

    result = simulate_fmu(str(built / "fmus" / "EHSPlant.fmu"), stop_time=0.05, step_size=1e-4,
                          output_interval=1e-4, start_values={"Vin": 1.5})
    model = Plant(PlantParameters())
    forces = [0.0]
    for _ in range(len(result) - 1):
        model.advance(1e-4, 1.5)
        forces.append(model.outputs()["F"])
    # fmpy steps by differences of its time grid, not by exactly 1e-4: rounding apart, the same model
    np.testing.assert_allclose(result["F"], forces, rtol=1e-12, atol=1e-9)


def test_fmus_run_where_only_fmpy_and_numpy_are_installed(built, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    pip = [sys.executable, "-m", "pip", "--python", str(python)]  # this pip, acting on the new environment
    # fmpy and what its simulate imports (not cmake, 89 MB, which only fmpy's builds from sources use)
    install = subprocess.run([*pip, "install", "-q", "--no-compile", "--no-deps", "fmpy", "numpy", "lxml", "attrs"],
                             capture_output=True, text=True)
    if install.returncode != 0:
        pytest.skip(f"no package index reachable: {install.stderr.strip().splitlines()[-1:]}")
    listed = subprocess.run([*pip, "list", "--format=freeze"], capture_output=True, text=True,
                            check=True).stdout.lower()
    assert "pythonfmu" not in listed and "scipy" not in listed and "ehsfmu" not in listed
    out = tmp_path / "controller.csv"
    run = subprocess.run([str(venv / "bin" / "fmpy"), "simulate", str(built / "fmus" / "HOSMCController.fmu"),
                          "--stop-time", "0.01", "--output-interval", "0.001", "--start-values", "F_ref",
                          "100", "--output-file", str(out)], capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    rows = np.genfromtxt(out, delimiter=",", names=True)
    assert len(rows) == 11 and np.all(np.isfinite(rows["Vin"])) and rows["Vin"][0] > 0


# --- SSP ------------------------------------------------------------------------------------

def test_ssp_validates_and_declares_the_paper_scenarios(ssp):
    system = read_ssp(ssp)
    assert system.scenarios == ["fig3", "fig6", "saturated", "uncertain"] and system.scenario == "fig3"
    assert [c.name for c in system.components] == ["reference", "controller", "plant", "sensor", "disturbance"]
    assert (system.start_time, system.stop_time, system.step_size) == (0.0, 10.0, 1e-4)
    fig6 = read_ssp(ssp, "fig6").component("reference").parameters
    assert {k: float(v) for k, (_, v) in fig6.items()} == {"offset": 1000.0, "amplitude": 300.0, "omega": 5.0}


def test_every_ssd_connector_exists_in_its_fmu_with_the_same_causality(ssp):
    from fmpy import read_model_description

    system = read_ssp(ssp)
    with zipfile.ZipFile(ssp) as archive:
        for component in system.components:
            description = read_model_description(archive.open(component.source))
            variables = {v.name: v for v in description.modelVariables}
            for name, kind in component.connectors.items():
                assert variables[name].causality == kind, f"{component.name}.{name}"


def test_bad_packages_give_one_clear_error(ssp, tmp_path):
    with pytest.raises(SspError, match="no such SSP file"):
        read_ssp(tmp_path / "missing.ssp")
    broken = tmp_path / "broken.ssp"
    broken.write_bytes(b"not a zip")
    with pytest.raises(SspError, match="not a zip archive"):
        read_ssp(broken)
    with pytest.raises(SspError, match="no scenario 'fig99'"):
        read_ssp(ssp, "fig99")
    unknown = tmp_path / "unknown.ssp"
    with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(unknown, "w") as target:
        for item in source.namelist():
            data = source.read(item)
            if item == "SystemStructure.ssd":
                data = data.replace(b'startConnector="F" endElement="sensor"',
                                    b'startConnector="Force" endElement="sensor"')
            target.writestr(item, data)
    with pytest.raises(SspError, match="plant has no output connector 'Force'"):
        read_ssp(unknown)


# --- master ---------------------------------------------------------------------------------

def test_gauss_seidel_order_puts_the_plant_before_the_sensor_and_the_controller(ssp):
    assert gauss_seidel_order(read_ssp(ssp)) == ["reference", "disturbance", "plant", "sensor", "controller"]


def test_a_loop_is_broken_at_a_component_whose_outputs_depend_on_no_input(ssp):
    """The plant's outputs depend on no input in InitialUnknowns, the sensor's and the controller's do; without
    that knowledge (every output depending on its inputs) the fewest connected inputs decide: the sensor first."""
    from ehsfmu.cosim.master import outputs_independent_of_inputs, package_model_descriptions

    system = read_ssp(ssp)
    descriptions = package_model_descriptions(system)
    assert {n for n, d in descriptions.items() if outputs_independent_of_inputs(d)} == {"reference", "plant",
                                                                                        "disturbance"}
    for description in descriptions.values():
        for unknown in description.initialUnknowns:
            unknown.dependencies = None  # "depends on every known"
    assert not outputs_independent_of_inputs(descriptions["plant"])
    assert gauss_seidel_order(system, descriptions) == ["reference", "disturbance", "sensor", "controller", "plant"]


def test_time_grid_is_exact_and_every_connector_is_recorded(fig3_runs):
    result = fig3_runs[1e-4]
    assert np.array_equal(result["time"], np.arange(50001) * 1e-4)
    assert result.dtype.names[0] == "time"
    assert "controller.F_meas" in result.dtype.names and "plant.P1" in result.dtype.names
    np.testing.assert_array_equal(result["controller.F_meas"], result["plant.F"])
    np.testing.assert_array_equal(result["plant.Vin"][1:], result["controller.Vin"][:-1])
    assert not result["plant.d1"].any() and not result["plant.d2"].any()
    np.testing.assert_allclose(result["reference.F_ref"], 1200 + 200 * np.sin(2 * result["time"]),
                               rtol=0, atol=1e-9)


def test_cosimulation_tracks_within_4_newton_at_h_1e_4(fig3_runs):
    assert _max_error(fig3_runs[1e-4]) <= 4.0


def test_cosimulation_error_converges_at_first_order(fig3_runs):
    ratio = _max_error(fig3_runs[1e-4]) / _max_error(fig3_runs[5e-5])
    assert 1.6 <= ratio <= 2.4


def test_linear_switching_is_as_smooth_as_the_continuous_law(ssp, fig3_runs):
    plant, controller, reference, _ = scenario_parameters(ssp, "fig3")
    continuous = solve_closed_loop(plant, controller, reference, stop_time=5.0, output_step=1e-4)
    cosim = fig3_runs[1e-4]
    tv_continuous = total_variation(continuous.v_in[continuous.time >= 2.0])
    tv_cosim = total_variation(cosim["controller.Vin"][cosim["time"] >= 2.0])
    assert abs(tv_cosim - tv_continuous) <= 0.2 * tv_continuous


def test_sign_switching_chatters(native_ssp, fig3_runs):
    sign = simulate_ssp(native_ssp, "fig3", {"controller.switching": 1, "controller.switching_gain": 5e6},
                        step=1e-4, stop=5.0)
    assert _max_error(sign) < 50.0  # it still tracks
    steady = sign["time"] >= 2.0
    tv_sign = total_variation(sign["controller.Vin"][steady])
    tv_linear = total_variation(fig3_runs[1e-4]["controller.Vin"][steady])
    assert tv_sign >= 10.0 * tv_linear


def test_jacobi_runs_and_differs_from_gauss_seidel(ssp):
    gs = simulate_ssp(ssp, "fig3", step=1e-4, stop=0.5)
    jacobi = simulate_ssp(ssp, "fig3", step=1e-4, stop=0.5, algorithm="jacobi")
    assert not np.array_equal(gs["plant.F"], jacobi["plant.F"])
    assert np.abs(gs["plant.F"] - jacobi["plant.F"]).max() < 50.0
    np.testing.assert_array_equal(jacobi["plant.Vin"][1:], jacobi["controller.Vin"][:-1])


def test_results_are_bit_reproducible(ssp):
    first = simulate_ssp(ssp, "fig6", step=1e-4, stop=0.2)
    second = simulate_ssp(ssp, "fig6", step=1e-4, stop=0.2)
    assert first.tobytes() == second.tobytes()


def test_parameter_overrides_reach_the_fmus(ssp):
    result = simulate_ssp(ssp, "fig3", {"reference.offset": 500.0, "plant.P1_0": 1e5}, step=1e-4, stop=0.01)
    assert result["reference.F_ref"][0] == 500.0
    assert result["plant.P1"][0] == 1e5
    with pytest.raises(ParameterError, match="controller has no parameter or input 'epsilon'"):
        CoSimulation(ssp, parameters={"controller.epsilon": 1.0})
    with pytest.raises(ParameterError, match="no component 'observer'"):
        CoSimulation(ssp, parameters={"observer.eps": 1.0})


def test_fmu_error_stops_the_run_and_keeps_the_rows(ssp):
    with CoSimulation(ssp, "fig3", {"reference.offset": 14000.0}) as cosim:
        with pytest.raises(CoSimulationError, match=r"plant failed in doStep at t = .* chamber volume") as info:
            cosim.run(step=1e-4, stop=2.0)
    error = info.value
    assert error.component == "plant" and 0.1 < error.time < 2.0
    assert len(error.result) > 100 and error.result["time"][-1] <= error.time
    assert np.all(np.isfinite(error.result["plant.F"]))


def test_invalid_parameter_reports_the_fmu_message(ssp):
    with CoSimulation(ssp, parameters={"controller.eps": -0.01}) as cosim:
        with pytest.raises(CoSimulationError, match=r"controller failed .*eps = -0.01 is invalid: allowed range > 0"):
            cosim.run(stop=0.01)


# --- CLI ------------------------------------------------------------------------------------

def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "ehsfmu.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


def test_cli_simulate_writes_csv_and_plot(ssp, tmp_path):
    out, png = tmp_path / "run.csv", tmp_path / "run.png"
    run = _cli("simulate", ssp, "--scenario", "fig6", "--stop", "0.05", "--set", "controller.Gamma=500",
               "--output", out, "--plot", png)
    assert run.returncode == 0, run.stderr
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "plant.F" in header and "controller.Vin" in header
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert len(data) == 501 and data["referenceF_ref"][0] == pytest.approx(1000.0)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args,message", [
    (("--set", "controller.eps=0"), "eps = 0.0 is invalid: allowed range > 0"),
    (("--set", "plant.mass=1"), "plant has no parameter or input 'mass'"),
    (("--set", "plant.m=heavy"), "plant.m = 'heavy' is not a valid Real"),
    (("--scenario", "fig9"), "no scenario 'fig9'"),
    (("--step", "0"), "'0' is invalid: allowed range > 0"),
    (("--step", "0.3", "--stop", "1"), "is not a whole number of steps"),
    (("--set", "nonsense"), "expected component.parameter=value"),
])
def test_cli_bad_input_is_one_line_and_non_zero(ssp, args, message):
    run = _cli("simulate", ssp, "--stop", "0.01", *args)
    assert run.returncode != 0
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], run.stderr
    assert "Traceback" not in run.stderr


def test_cli_missing_package(tmp_path):
    run = _cli("simulate", tmp_path / "none.ssp")
    assert run.returncode == 1 and "no such SSP file" in run.stderr


def test_cli_figures_writes_every_figure_and_the_table(native_ssp, tmp_path):
    run = _cli("figures", "--ssp", native_ssp, "--outdir", tmp_path, "--stop", "2.5", "--step", "2e-4")
    assert run.returncode == 0, run.stderr
    names = {"fig2_estimation_error.png", "fig3_response.png", "fig4_tracking_error.png",
             "fig5_control_input.png", "fig6_response.png", "switching_linear_vs_sign.png",
             "fig7_estimation_error_eps.png", "fig8_responses_gamma.png", "fig9_tracking_error_gamma.png",
             "saturated_valve.png", "observer_peaking.png", "realistic_actuator.png"}
    for name in names:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    table = (tmp_path / "metrics.md").read_text().splitlines()
    rows = [line for line in table if line.startswith("| ")][1:]
    # 27, with on the higher-fidelity plant the paper's law, its two variants, PIOBC and PI; and 6 fair rows: the
    # PI tuned at the step and the sampled-data design on fig3, fig6 and the higher-fidelity plant
    assert len(rows) == 33
    assert (tmp_path / "rate.png").read_bytes()[:4] == b"\x89PNG"
    rate = (tmp_path / "rate.md").read_text()
    assert "| sampled-data |" in rate and "| tuned PI |" in rate and "Where each form holds" in rate
    continuous = next(r for r in rows if r.startswith("| fig3 continuous"))
    cosim = next(r for r in rows if r.startswith("| fig3 co-simulation |"))
    assert float(continuous.split("|")[2]) < 1e-3 < float(cosim.split("|")[2])


@pytest.mark.fmu
def test_figure_runs_give_the_same_table_rows_on_both_editions(built):
    """figures runs on the native packages by default; a subset of its rows on both editions."""
    from ehsfmu.studies.figures import _metrics, figure_jobs
    from ehsfmu.studies.metrics import markdown_table

    names = ("fig3 co-simulation", "fig3 co-simulation, PI", "saturated co-simulation (±10 V)",
             "fig3 co-simulation, HF plant, HOSMC", "uncertain co-simulation, compensated")
    tables = []
    for folder in (built / "ssp", built / "ssp" / "native"):
        jobs = figure_jobs(folder / "EHSForceControl.ssp", step=2e-4, stop=2.5)
        tables.append(markdown_table({name: _metrics(jobs[name].run()) for name in names}))
    assert tables[0] == tables[1] and tables[0].count("\n") == 2 + len(names)


def test_cli_build_makes_fmus_and_packages_from_a_project_folder(root, tmp_path):
    import shutil

    project = tmp_path / "project"
    (project / "fmus").mkdir(parents=True)
    (project / "ssp").mkdir()
    for script in (root / "fmus").glob("*.py"):
        shutil.copy2(script, project / "fmus")
    for source in (root / "ssp").glob("*.ssd"):
        shutil.copy2(source, project / "ssp")
    for folder in (p for p in (root / "ssp").iterdir() if p.is_dir()):
        shutil.copytree(folder, project / "ssp" / folder.name)
    run = _cli("build", "--root", project)
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in (project / "fmus").glob("*.fmu")) == sorted(f"{n}.fmu" for n in FMU_SCRIPTS)
    assert read_ssp(project / "ssp" / "EHSForceControl.ssp").scenarios == ["fig3", "fig6", "saturated",
                                                                            "uncertain"]
    bad = _cli("build", "--root", tmp_path / "nowhere")
    assert bad.returncode == 1 and "not the project folder" in bad.stderr


def test_cli_convergence_writes_table_and_plot(native_ssp, tmp_path):
    run = _cli("convergence", native_ssp, "--scenario", "fig3", "--steps", "4e-4,2e-4", "--stop", "2.2",
               "--outdir", tmp_path)
    assert run.returncode == 0, run.stderr
    table = (tmp_path / "convergence_fig3.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| 1000 |")]
    assert [r.split("|")[2].strip() for r in rows] == ["0.0004", "0.0002", "continuous"]
    coarse, fine, limit = (float(r.split("|")[3]) for r in rows)
    assert coarse > fine > limit
    assert (tmp_path / "convergence_fig3.png").read_bytes()[:4] == b"\x89PNG"


def test_failing_fmus_leave_the_host_process_healthy(ssp):
    """Bad parameters, repeated in one process, must not corrupt the host (checked in a child)."""
    script = f"""
import gc
from ehsfmu.cosim.master import CoSimulationError, simulate_ssp
simulate_ssp({str(ssp)!r}, "fig3", step=1e-4, stop=0.01)
for name in ("controller.eps", "plant.m", "reference.omega", "disturbance.omega") * 3:
    try:
        simulate_ssp({str(ssp)!r}, "fig3", {{name: -1.0}}, step=1e-4, stop=0.01)
    except CoSimulationError as error:
        assert "is invalid" in str(error), error
    else:
        raise SystemExit("no error for " + name)
gc.collect()
from ehsfmu.studies.continuous import simulate_closed_loop
simulate_closed_loop(stop_time=0.5)
gc.collect()
print("healthy")
"""
    # the script ends as any script ends: the interpreter's exit, with the FMU libraries' exit handlers, is
    # part of a healthy process
    run = subprocess.run([sys.executable, "-X", "faulthandler", "-c", script], capture_output=True, text=True)
    assert run.returncode == 0 and "healthy" in run.stdout, run.stderr[-2000:]


def test_running_fmus_leaves_sys_path_as_it_was(ssp):
    # pythonfmu prepends the FMU's resources; left there, the FMU's embedded copy of ehsfmu would
    # shadow the installed package for later imports (and for processes spawned from this one).
    before = list(sys.path)
    simulate_ssp(ssp, "fig3", stop=0.001)
    assert sys.path == before
