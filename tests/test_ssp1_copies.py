"""Tier 3: the SSP 1.0 copies of the FMI 3.0 packages (ssp/fmi3/ssp1/), for engines that read SSP 1.0 only.

Each copy holds the FMI 3.0 FMUs of its SSP 2.0 twin in ``ssp/fmi3/`` and the SSD and SSVs of the
FMI 2.0 packages byte for byte; it must validate against fmpy's SSP 1.0 schemas, read as its twin
in every scenario and run as its twin bit for bit.
"""
from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from ehsfmu.build import EDITIONS, SSP1_COPIES
from ehsfmu.cosim.master import CoSimulation, CoSimulationError
from ehsfmu.cosim.ssp import NS, read_ssp

pytestmark = pytest.mark.fmu

SCENARIOS = ("fig3", "fig6", "saturated", "uncertain")
#: SSP 1.0 name of each FMI 3.0 variable type behind the packages' connectors.
SSP1_NAME_OF_FMI3 = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}


def _stems(root: Path) -> list[str]:
    return [ssd.stem for ssd in sorted((root / "ssp").glob("*.ssd"))]


@pytest.fixture(scope="module")
def copies(built, fmi3) -> Path:
    """The folder of the SSP 1.0 copies (``fmi3`` first: without a C compiler there are none, and it says so)."""
    return built / "ssp" / SSP1_COPIES["fmi3"]


@pytest.fixture(scope="module")
def ssp1_schemas():
    import fmpy

    folder = Path(fmpy.__file__).parent / "ssp" / "schema"
    return {kind: etree.XMLSchema(etree.parse(str(folder / f"SystemStructure{kind}.xsd")))
            for kind in ("Description", "ParameterValues")}


def _members(package: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(package) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def _fmi_version_and_types(fmu: bytes) -> tuple[str, dict[str, str]]:
    import io

    with zipfile.ZipFile(io.BytesIO(fmu)) as archive:
        description = etree.fromstring(archive.read("modelDescription.xml"))
    return description.get("fmiVersion"), {v.get("name"): etree.QName(v).localname
                                           for v in description.find("ModelVariables")}


def test_build_writes_one_ssp1_copy_per_fmi3_package_below_them(root, built, fmi3, copies):
    assert SSP1_COPIES["fmi3"].parent == Path(EDITIONS["fmi3"])  # below ssp/fmi3/, not beside it
    stems = _stems(root)
    assert stems == sorted(PACKAGES)
    assert sorted(p.stem for p in copies.glob("*.ssp")) == sorted(p.stem for p in fmi3.glob("*.ssp")) == stems
    # a scan of ssp/fmi3/*.ssp (what --edition fmi3 looks at) finds the SSP 2.0 packages only, one per system
    assert {_members(p)["SystemStructure.ssd"].split(b'version="', 1)[1][:3] for p in fmi3.glob("*.ssp")} == {b"2.0"}


PACKAGES = ("EHSForceControl", "EHSForceControl_PIOBC", "EHSForceControl_PI", "EHSForceControl_Sampled",
            "EHSForceControlHF", "EHSForceControlHF_PIOBC", "EHSForceControlHF_PI", "EHSForceControlHF_Sampled")


@pytest.mark.parametrize("stem", PACKAGES)
def test_an_ssp1_copy_is_valid_ssp1_with_the_fmi3_fmus_and_the_fmi2_packages_ssd_and_ssvs(
        built, fmi3, copies, ssp1_schemas, stem):
    from fmpy.ssp.ssd import read_ssd, read_ssv

    copy, twin = _members(copies / f"{stem}.ssp"), _members(fmi3 / f"{stem}.ssp")
    fmi2 = _members(built / "ssp" / "native" / f"{stem}.ssp")
    assert sorted(copy) == sorted(twin) == sorted(fmi2)
    documents = [name for name in copy if name == "SystemStructure.ssd" or name.endswith(".ssv")]
    assert len(documents) == 1 + 4 * 14  # the SSD; per scenario fourteen sets (the sensor's and the PIOBC paper's included)
    parameter_types = set()
    for name in documents:
        document = etree.fromstring(copy[name])
        schema = ssp1_schemas["Description" if name.endswith(".ssd") else "ParameterValues"]
        assert schema.validate(document), (name, str(schema.error_log))
        assert document.get("version") == "1.0", name
        assert copy[name] == fmi2[name], name  # the SSP 1.0 files as written, byte for byte
        parameter_types |= {etree.QName(value).localname
                            for value in document.iterfind("ssv:Parameters/ssv:Parameter/*", NS)}
    assert parameter_types == {"Real", "Integer", "Boolean"}  # SSP 1.0's names, no Float64 or Int32
    # fmpy's reader (its own SSP 1.0 validation) takes the copy and every parameter set in it
    assert read_ssd(str(copies / f"{stem}.ssp"), validate=True).name == read_ssp(fmi3 / f"{stem}.ssp").name
    for name in (name for name in documents if name.endswith(".ssv")):
        assert read_ssv(str(copies / f"{stem}.ssp"), resource=name, validate=True).parameters, name
    ssd = etree.fromstring(copy["SystemStructure.ssd"])
    checked = 0
    for component in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        source = component.get("source")
        assert copy[source] == twin[source], source  # the SSP 2.0 twin's FMUs
        fmi_version, types = _fmi_version_and_types(copy[source])
        assert fmi_version == "3.0", source
        for connector in component.iterfind("ssd:Connectors/ssd:Connector", NS):
            (typed,) = list(connector)
            assert etree.QName(typed).localname == SSP1_NAME_OF_FMI3[types[connector.get("name")]], \
                (component.get("name"), connector.get("name"))
            checked += 1
    assert checked >= 30


@pytest.mark.parametrize("stem", PACKAGES)
def test_an_ssp1_copy_reads_in_every_scenario_as_its_ssp2_twin(fmi3, copies, stem):
    copy = copies / f"{stem}.ssp"
    assert read_ssp(copy).scenarios == list(SCENARIOS)
    for scenario in (None, *SCENARIOS):
        one, two = read_ssp(copy, scenario), read_ssp(fmi3 / f"{stem}.ssp", scenario)
        assert one.scenario == (scenario or "fig3")
        assert dataclasses.replace(one, path=two.path) == two, scenario


def _run(package: Path, scenario: str, stop: float):
    """The master's run at the package's own step; a failure's rows and message (the HF PIOBC fails)."""
    with CoSimulation(package, scenario) as cosim:
        try:
            return cosim.run(stop=stop), None
        except CoSimulationError as error:
            return error.result, str(error)


def test_the_master_runs_every_ssp1_copy_as_its_ssp2_twin_bit_for_bit(root, fmi3, copies):
    failures = 0
    for stem in _stems(root):
        for scenario in SCENARIOS:
            (one, failure1), (two, failure2) = (_run(copies / f"{stem}.ssp", scenario, 0.5),
                                                _run(fmi3 / f"{stem}.ssp", scenario, 0.5))
            assert failure1 == failure2, (stem, scenario)
            failures += failure1 is not None
            assert one.dtype.names == two.dtype.names and len(one) > 100, (stem, scenario)
            assert one.tobytes() == two.tobytes(), (stem, scenario)
            assert np.all(np.isfinite(one["plant.F"])), (stem, scenario)
    assert failures < 4 * 8 / 2  # most runs go the whole way: the comparison is not of two failures
