"""Tier 3: the model descriptions tell the truth about initialization, dependencies, the experiment, the sources.

- Every output is computed at initialization: ``initial="calculated"``, no start value, and
  an InitialUnknown whose input dependencies are the interface table's declaration
  (pythonfmu, native FMI 2.0, native FMI 3.0).
- The declaration is what the FMUs do: perturb each input in initialization mode and watch
  every output after ``exitInitializationMode`` (an output changes exactly for the inputs
  declared); after a step, setting an input changes no output until the next step
  (``Outputs`` dependencies are empty), all 8 models, both native editions.
- Every FMU has the ``DefaultExperiment`` of the scenarios it is made for.
- Each native FMU's ``sources/`` holds the C files its binary links, no other model's.
- docs/fmu-interfaces.md lists every FMU's variables and its FMI 3.0 ``time`` as the FMUs declare them.
"""
from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.fmi3 import FMU3Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from ehsfmu.fmi.native_edition import MODEL_MODULES, fmu_headers, fmu_sources  # noqa: E402
from ehsfmu.models.interfaces import INTERFACES, Interface  # noqa: E402
from ehsfmu.models.parameters import PIParameters  # noqa: E402

pytestmark = pytest.mark.fmu

NAMES = list(INTERFACES)
EDITIONS = {"pythonfmu": "", "native": "native", "fmi3": "fmi3"}
#: Inputs in initialization mode where no law saturates (the PI's error is 1 N), so that a
#: dependency shows in the outputs.
BASE = {"F_meas": 1199.0, "F_ref": 1200.0, "dF_ref": 400.0, "d2F_ref": -800.0, "d3F_ref": -1600.0,
        "Vin": 1.0, "d1": 10.0, "d2": 20.0, "F": 1201.0}


def _fmu(built, edition: str, name: str) -> Path:
    path = built / "fmus" / EDITIONS[edition] / f"{name}.fmu"
    if not path.is_file():
        pytest.skip(f"the {edition} edition was not built (no C compiler)")
    return path


def _perturbed(value: float) -> float:
    return value * (1.0 + 1e-3) + 1e-3


# --- the declarations ------------------------------------------------------------------------

@pytest.mark.parametrize("edition", list(EDITIONS))
@pytest.mark.parametrize("name", NAMES)
def test_every_output_is_calculated_at_initialization_with_its_declared_dependencies(built, edition, name):
    fmu = _fmu(built, edition, name)
    description = read_model_description(str(fmu))
    interface = INTERFACES[name]
    outputs = [v for v in description.modelVariables if v.causality == "output"]
    parameters = {v for v in description.modelVariables if v.causality == "parameter"}
    assert [v.name for v in outputs] == [n for n, _, _ in interface.outputs]
    assert all(v.initial == "calculated" and v.start is None for v in outputs)
    assert [u.variable for u in description.initialUnknowns] == outputs
    for unknown in description.initialUnknowns:
        inputs = sorted(v.name for v in unknown.dependencies if v.causality == "input")
        assert inputs == sorted(interface.initial_inputs(unknown.variable.name)), unknown.variable.name
        assert set(unknown.dependencies) - {v for v in unknown.dependencies if v.causality == "input"} == parameters
    assert [u.variable for u in description.outputs] == outputs
    assert all(u.dependencies == [] for u in description.outputs)
    assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize("edition", list(EDITIONS))
@pytest.mark.parametrize("name", NAMES)
def test_every_fmu_has_the_default_experiment_of_its_scenarios(built, edition, name):
    experiment = read_model_description(str(_fmu(built, edition, name))).defaultExperiment
    assert experiment is not None
    stop, step = INTERFACES[name].default_experiment
    assert (float(experiment.startTime), float(experiment.stopTime), float(experiment.stepSize)) == (0.0, stop, step)
    assert (stop, step) == (10.0, 1e-4)


def test_a_declaration_naming_a_variable_the_fmu_lacks_is_refused():
    with pytest.raises(ValueError, match="PI: initial dependency Vin <- \\('F_measured',\\)"):
        Interface("PI", "x", PIParameters, (("F_meas", "N", "m"),), (("Vin", "V", "v"),),
                  initial_dependencies=(("Vin", ("F_measured",)),))


# --- the behaviour ---------------------------------------------------------------------------

class _Driver:
    """One native FMU through fmpy (FMI 2.0 or 3.0): initialize with inputs, step, read outputs."""

    def __init__(self, path: Path, version: int):
        self.description = read_model_description(str(path))
        self.refs = {v.name: v.valueReference for v in self.description.modelVariables}
        self.types = {v.name: v.type for v in self.description.modelVariables}
        self.inputs = [v.name for v in self.description.modelVariables if v.causality == "input"]
        self.outputs = [v.name for v in self.description.modelVariables if v.causality == "output"]
        self.version = version
        self.unzipped = extract(str(path))

    def _instance(self):
        if self.version == 2:
            fmu = FMU2Slave(guid=self.description.guid, unzipDirectory=self.unzipped,
                            modelIdentifier=self.description.coSimulation.modelIdentifier, instanceName="probe")
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu = FMU3Slave(guid=self.description.instantiationToken, unzipDirectory=self.unzipped,
                            modelIdentifier=self.description.coSimulation.modelIdentifier, instanceName="probe")
            fmu.instantiate()
            fmu.enterInitializationMode(startTime=0.0)
        return fmu

    def _set(self, fmu, values: dict):
        refs, numbers = [self.refs[n] for n in values], list(values.values())
        if refs:
            (fmu.setReal if self.version == 2 else fmu.setFloat64)(refs, numbers)

    def _set_parameters(self, fmu, parameters: dict):
        for name, value in parameters.items():
            setter = {"Real": "setReal", "Float64": "setFloat64", "Integer": "setInteger", "Int32": "setInt32",
                      "Boolean": "setBoolean"}[self.types[name]]
            getattr(fmu, setter)([self.refs[name]], [value])

    def _get(self, fmu) -> list[float]:
        return (fmu.getReal if self.version == 2 else fmu.getFloat64)([self.refs[n] for n in self.outputs])

    def run(self, values: dict, after_step: dict | None = None, parameters: dict | None = None):
        """Outputs after initialization, after one step, and after setting ``after_step`` (no step)."""
        fmu = self._instance()
        self._set_parameters(fmu, parameters or {})
        self._set(fmu, {n: values[n] for n in self.inputs})
        fmu.exitInitializationMode()
        initialized = self._get(fmu)
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-4)
        stepped = self._get(fmu)
        self._set(fmu, after_step or {})
        unchanged = self._get(fmu)
        fmu.terminate()
        fmu.freeInstance()
        return initialized, stepped, unchanged


def _measured_dependencies(driver: _Driver, parameters: dict | None = None) -> dict:
    """The inputs each output's value after initialization changes with (each input perturbed alone); checks
    on the way that inputs set after a step reach no output before the next step, and that a step sees them."""
    base_initialized, base_stepped, _ = driver.run(BASE, parameters=parameters)
    measured = {output: set() for output in driver.outputs}
    for name_in in driver.inputs:
        values = dict(BASE, **{name_in: _perturbed(BASE[name_in])})
        perturbed = {n: _perturbed(BASE[n]) for n in driver.inputs}
        initialized, stepped, after_setting = driver.run(values, after_step=perturbed, parameters=parameters)
        for output, before, after in zip(driver.outputs, base_initialized, initialized):
            if before != after:
                measured[output].add(name_in)
        # inputs set after a step reach no output before the next step: Outputs dependencies=""
        assert after_setting == stepped, name_in
    if driver.inputs:  # the perturbation is large enough to be seen: every step depends on the inputs
        _, stepped, _ = driver.run({n: _perturbed(v) for n, v in BASE.items()}, parameters=parameters)
        assert stepped != base_stepped
    return measured


def _declared_dependencies(driver: _Driver) -> dict:
    return {u.variable.name: {v.name for v in u.dependencies if v.causality == "input"}
            for u in driver.description.initialUnknowns}


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", NAMES)
def test_perturbing_each_input_changes_exactly_the_outputs_declared_to_depend_on_it(built, name, version):
    """One declaration covers every design of an FMU (a parameter picks it): it is the union of what each does."""
    driver = _Driver(_fmu(built, "native" if version == 2 else "fmi3", name), version)
    measured = _measured_dependencies(driver)
    if name == "HOSMCController":
        sampled = _measured_dependencies(driver, {"design": 1})
        measured = {output: measured[output] | sampled[output] for output in measured}
    assert measured == _declared_dependencies(driver)


@pytest.mark.parametrize("version", [2, 3])
def test_the_sampled_design_s_initial_outputs_depend_on_what_its_model_says(built, version):
    """HOSMCController with design = 1, perturbing each input in initialization mode: at its first sample Vin
    depends on every input (the reference model starts at F_meas, its jerk carries the reference's
    derivatives), while the observer has not run and the surface is still zero."""
    driver = _Driver(_fmu(built, "native" if version == 2 else "fmi3", "HOSMCController"), version)
    measured = _measured_dependencies(driver, {"design": 1})
    assert measured == {"Vin": set(driver.inputs), "xhat1": set(), "xhat2": set(), "xhat3": set(), "s": set()}


@pytest.mark.parametrize("version", [2, 3])
def test_the_sampled_design_depends_on_no_input_it_does_not_declare(built, version):
    """The declaration must cover both designs (design is a parameter, the description is one): fewer actual
    dependencies than declared are allowed, an undeclared one is not."""
    driver = _Driver(_fmu(built, "native" if version == 2 else "fmi3", "HOSMCController"), version)
    measured, declared = _measured_dependencies(driver, {"design": 1}), _declared_dependencies(driver)
    assert all(measured[output] <= declared[output] for output in driver.outputs), (measured, declared)


# --- sources/ ---------------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", NAMES)
def test_each_native_fmu_ships_the_c_files_its_binary_links_and_no_other_models(built, name, version):
    fmu = _fmu(built, "native" if version == 2 else "fmi3", name)
    with zipfile.ZipFile(fmu) as archive:
        shipped = {Path(n).name for n in archive.namelist() if n.startswith("sources/") and n.endswith((".c", ".h"))}
    generated = Path("generated")
    expected = {p.name for p in [*fmu_sources(name, version, generated), *fmu_headers(name, version, generated)]}
    assert shipped == expected
    own = f"{MODEL_MODULES[name]}.c"
    others = {f"{m}.c" for m in MODEL_MODULES.values()} - {own}
    assert own in shipped
    needed = {"plant.c"} if name in ("EHSPlantHF", "HOSMCController", "PIOBCController") else set()
    assert shipped & others == needed, "a model file the binary does not need is shipped"
    assert {"fmi2.c", "fmi3.c"} & shipped == {f"fmi{version}.c"}


# --- the interfaces page ------------------------------------------------------------------------

def test_the_interfaces_page_is_the_generated_one(root):
    """Every FMU's section of docs/fmu-interfaces.md is what ehsfmu.fmi.interface_docs generates from the
    interface tables (regenerate: python -m ehsfmu.fmi.interface_docs docs/fmu-interfaces.md)."""
    from ehsfmu.fmi.interface_docs import updated_page

    page = (root / "docs" / "fmu-interfaces.md").read_text()
    assert page == updated_page(page)
    for interface in INTERFACES.values():
        assert f"## `{interface.name}`" in page


@pytest.mark.parametrize("name", NAMES)
def test_the_interfaces_page_gives_each_fmi3_fmu_s_time_and_variables_as_declared(root, built, name):
    import re

    page = (root / "docs" / "fmu-interfaces.md").read_text()
    section = page[page.index(f"## `{name}`"):]
    section = section[:section.index("\n## ", 1)]
    description = read_model_description(str(built / "fmus" / "fmi3" / f"{name}.fmu"))
    references = {v.name: v.valueReference for v in description.modelVariables}
    (time_reference,) = re.findall(r"`time` \[s\] has value reference (\d+)", section)
    assert int(time_reference) == references["time"]
    rows = dict(re.findall(r"^\| `(\w+)` \| (\d+) \|", section, re.M))
    assert {n: int(r) for n, r in rows.items()} == {n: r for n, r in references.items() if n != "time"}
