"""Tier 3: the FMI 3.0 packages are SSP 2.0, the FMI 2.0 packages stay SSP 1.0, one reader for both.

The SSP 2.0 schemas are vendored in ``tests/data/ssp2/`` (see its README) and applied with lxml.
"""
from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from lxml import etree

from ehsfmu.build import SSP1_COPIES
from ehsfmu.cosim.ssp import NS, SSP2_TYPES, SspError, pack_ssp, read_ssp

pytestmark = pytest.mark.fmu

SCHEMAS = Path(__file__).with_name("data") / "ssp2"
PACKAGES = ("EHSForceControl", "EHSForceControl_PIOBC", "EHSForceControl_PI", "EHSForceControl_Sampled",
            "EHSForceControlHF", "EHSForceControlHF_PIOBC", "EHSForceControlHF_PI", "EHSForceControlHF_Sampled")
SSP1_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


@pytest.fixture(scope="module")
def schemas():
    return {kind: etree.XMLSchema(file=str(SCHEMAS / f"SystemStructure{kind}.xsd"))
            for kind in ("Description", "ParameterValues")}


def _members(package: Path):
    """The package's SSD and SSVs, parsed by lxml."""
    with zipfile.ZipFile(package) as archive:
        return {name: etree.fromstring(archive.read(name)) for name in archive.namelist()
                if name == "SystemStructure.ssd" or name.endswith(".ssv")}


def _fmu_types(package: Path, source: str) -> tuple[str, dict[str, str]]:
    """FMI version and variable types of a component's FMU, read from its model description by lxml."""
    with zipfile.ZipFile(package) as archive, zipfile.ZipFile(archive.open(source)) as fmu:
        description = etree.fromstring(fmu.read("modelDescription.xml"))
    if description.get("fmiVersion").startswith("2."):
        return "2.0", {v.get("name"): v[0].tag for v in description.find("ModelVariables")}
    return "3.0", {v.get("name"): v.tag for v in description.find("ModelVariables")}


def _connector_types(ssd):
    """(component, connector, type element name, FMU source) of every typed connector of an SSD."""
    for component in ssd.iterfind(".//ssd:Component", NS):
        for connector in component.iterfind("ssd:Connectors/ssd:Connector", NS):
            for typed in connector:
                yield component.get("name"), connector.get("name"), etree.QName(typed).localname, \
                    component.get("source")


@pytest.mark.parametrize("package", PACKAGES)
def test_the_fmi3_packages_are_ssp2_valid_against_its_schemas_with_their_fmus_types(fmi3, schemas, package):
    members = _members(fmi3 / f"{package}.ssp")
    assert len(members) == 1 + 4 * 14  # the SSD; per scenario fourteen sets (the sensor's and the PIOBC paper's included)
    for name, root in members.items():
        schema = schemas["Description" if name.endswith(".ssd") else "ParameterValues"]
        assert schema.validate(root), (name, str(schema.error_log))
        assert root.get("version") == "2.0", name
        assert etree.QName(root).namespace in (NS["ssd"], NS["ssv"])  # SSP 2.0 keeps the SSP1 namespaces
        assert not [e for e in root.iter() if etree.QName(e).localname in ("Real", "Integer")], name
    seen = set()
    for component, connector, kind, source in _connector_types(members["SystemStructure.ssd"]):
        fmi_version, types = _fmu_types(fmi3 / f"{package}.ssp", source)
        assert fmi_version == "3.0"
        assert kind == types[connector], (component, connector)
        seen.add(kind)
    assert {"Float64", "Boolean"} <= seen <= {"Float64", "Int32", "Boolean"}  # Int32: HOSMC's observer, switching
    parameter_types = {etree.QName(value).localname for root in members.values()
                       for value in root.iterfind("ssv:Parameters/ssv:Parameter/*", NS)}
    assert parameter_types == {"Float64", "Int32", "Boolean"}


@pytest.mark.parametrize("edition", ["pythonfmu", "native"])
def test_the_fmi2_packages_stay_ssp1_and_fmpy_reads_and_validates_them(built, schemas, edition):
    from fmpy.ssp.ssd import read_ssd, read_ssv

    folder = built / "ssp" / ("native" if edition == "native" else "")
    for package in PACKAGES:
        path = folder / f"{package}.ssp"
        ssd = read_ssd(str(path), validate=True)  # fmpy's SSP 1.0 schemas
        assert ssd.version == "1.0" and ssd.name == read_ssp(path).name
        for name, root in _members(path).items():
            assert root.get("version") == "1.0", (package, name)
            if name.endswith(".ssv"):
                assert read_ssv(str(path), resource=name, validate=True).parameters, (package, name)
            schema = schemas["Description" if name.endswith(".ssd") else "ParameterValues"]
            assert schema.validate(root), (package, name, str(schema.error_log))  # SSP 1.0 is SSP 2.0 too
        for component, connector, kind, source in _connector_types(_members(path)["SystemStructure.ssd"]):
            fmi_version, types = _fmu_types(path, source)
            assert fmi_version == "2.0" and kind == types[connector] and kind in SSP1_TYPES


def test_fmpy_refuses_the_ssp2_packages_which_read_ssp_reads(fmi3):
    from fmpy.ssp.ssd import read_ssd

    with pytest.raises(Exception, match="attribute 'version'.*'2.0' is not accepted"):
        read_ssd(str(fmi3 / "EHSForceControl.ssp"), validate=True)
    assert read_ssp(fmi3 / "EHSForceControl.ssp").name == "EHSForceControl"


@pytest.mark.parametrize("package", PACKAGES)
def test_read_ssp_gives_the_same_description_for_the_ssp2_and_the_ssp1_package(built, fmi3, package):
    scenarios = read_ssp(fmi3 / f"{package}.ssp").scenarios
    assert scenarios == ["fig3", "fig6", "saturated", "uncertain"]
    for scenario in (None, *scenarios):
        two = read_ssp(fmi3 / f"{package}.ssp", scenario)
        one = read_ssp(built / "ssp" / "native" / f"{package}.ssp", scenario)
        assert dataclasses.replace(two, path=one.path) == one, scenario
        assert {kind for c in two.components for kind, _ in c.parameters.values()} <= {"Real", "Integer", "Boolean"}


# --- packing --------------------------------------------------------------------------------

def test_pack_ssp_chooses_the_version_by_the_fmus_and_packs_fmi3_as_ssp1_when_asked(built, root, tmp_path):
    ssd = root / "ssp" / "EHSForceControl.ssd"
    for folder, version in (("fmi3", "2.0"), ("native", "1.0"), ("", "1.0")):
        fmu_dir = built / "fmus" / folder
        if not (fmu_dir / "EHSPlant.fmu").is_file():
            continue
        package = pack_ssp(ssd, fmu_dir, tmp_path / f"auto_{folder or 'pythonfmu'}.ssp")
        assert _members(package)["SystemStructure.ssd"].get("version") == version, folder
    if (built / "fmus" / "fmi3" / "EHSPlant.fmu").is_file():
        # asked for SSP 1.0, the FMI 3.0 FMUs come with the SSP 1.0 files as written (Real for Float64)
        one = pack_ssp(ssd, built / "fmus" / "fmi3", tmp_path / "one.ssp", version="1.0")
        with zipfile.ZipFile(one) as archive:
            assert archive.read("SystemStructure.ssd") == ssd.read_bytes()
            assert archive.read("resources/fig3/HOSMC.ssv") == (root / "ssp" / "fig3" / "HOSMC.ssv").read_bytes()
            assert _fmu_types(one, "resources/EHSPlant.fmu")[0] == "3.0"
    with pytest.raises(SspError, match="SSP version '3.0' is not one of 1.0, 2.0"):
        pack_ssp(ssd, built / "fmus", tmp_path / "three.ssp", version="3.0")


def test_pack_ssp_refuses_ssp1_for_an_fmi3_variable_type_ssp1_cannot_name(built, fmi3, root, tmp_path):
    """A Float32 variable has no SSP 1.0 type: as SSP 1.0 it is refused, typed or not; as SSP 2.0 it is a mismatch."""
    fmu_dir = built / "fmus" / "fmi3"
    narrowed = tmp_path / "fmus"
    shutil.copytree(fmu_dir, narrowed)
    controller = narrowed / "HOSMCController.fmu"
    with zipfile.ZipFile(fmu_dir / "HOSMCController.fmu") as source, zipfile.ZipFile(controller, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                assert b'<Float64 name="Vmax"' in data
                data = data.replace(b'<Float64 name="Vmax"', b'<Float32 name="Vmax"')
            target.writestr(item, data)
    ssd = root / "ssp" / "EHSForceControl.ssd"
    untyped = tmp_path / "untyped" / "EHSForceControl.ssd"
    untyped.parent.mkdir()
    untyped.write_text(ssd.read_text().replace(
        '<ssd:Connector name="Vmax" kind="parameter"><ssc:Real unit="V"/></ssd:Connector>',
        '<ssd:Connector name="Vmax" kind="parameter"/>', 1))
    for source in (ssd, untyped):
        with pytest.raises(SspError, match=re.escape(
                "connector controller.Vmax: its variable in HOSMCController.fmu is Float32 (FMI 3.0), which SSP 1.0 "
                "has no type for: pack it as SSP 2.0")):
            pack_ssp(source, narrowed, tmp_path / "one.ssp", version="1.0")
    assert not (tmp_path / "one.ssp").exists()
    with pytest.raises(SspError, match=re.escape("connector controller.Vmax is Float64 in SSP 2.0, but its variable in "
                                                 "HOSMCController.fmu is Float32 (FMI 3.0)")):
        pack_ssp(ssd, narrowed, tmp_path / "two.ssp")


def test_ssp2_packages_of_fmi2_fmus_read_and_run_as_their_ssp1_packages(built, root, tmp_path):
    """SSP 2.0 also defines FMI 2.0 components (Float64 connectors carry their Real variables)."""
    from ehsfmu.cosim.master import simulate_ssp

    fmu_dir = built / "fmus" / "native"
    if not (fmu_dir / "EHSPlant.fmu").is_file():
        pytest.skip("the native edition was not built (no C compiler)")
    two = pack_ssp(root / "ssp" / "EHSForceControl.ssd", fmu_dir, tmp_path / "two.ssp", version="2.0")
    one = built / "ssp" / "native" / "EHSForceControl.ssp"
    assert dataclasses.replace(read_ssp(two, "fig6"), path=one) == read_ssp(one, "fig6")
    assert simulate_ssp(two, "fig3", stop=0.05).tobytes() == simulate_ssp(one, "fig3", stop=0.05).tobytes()


def test_pack_ssp_refuses_a_connector_type_that_is_not_its_fmu_variables(built, root, tmp_path):
    ssd = tmp_path / "Mistyped.ssd"
    text = (root / "ssp" / "EHSForceControl.ssd").read_text()
    ssd.write_text(text.replace('<ssd:Connector name="observer" kind="parameter"><ssc:Integer/>',
                                '<ssd:Connector name="observer" kind="parameter"><ssc:Real/>'))
    fmu_dir = built / "fmus" / "fmi3"
    if not (fmu_dir / "EHSPlant.fmu").is_file():
        fmu_dir = built / "fmus"
        message = "connector controller.observer is Real in SSP 1.0, but its variable in HOSMCController.fmu is Integer"
    else:
        message = ("connector controller.observer is Float64 in SSP 2.0, but its variable in HOSMCController.fmu "
                   "is Int32 (FMI 3.0)")
    with pytest.raises(SspError, match=re.escape(message)):
        pack_ssp(ssd, fmu_dir, tmp_path / "mistyped.ssp")


def test_pack_ssp_refuses_a_connector_its_fmu_does_not_have(built, root, tmp_path):
    ssd = tmp_path / "Unknown.ssd"
    text = (root / "ssp" / "EHSForceControl.ssd").read_text()
    ssd.write_text(text.replace('<ssd:Connector name="Vmax" kind="parameter"><ssc:Real unit="V"/></ssd:Connector>',
                                '<ssd:Connector name="Vmax" kind="parameter"><ssc:Real unit="V"/></ssd:Connector>'
                                '<ssd:Connector name="Vmin" kind="parameter"><ssc:Real unit="V"/></ssd:Connector>', 1))
    with pytest.raises(SspError, match="connector controller.Vmin has no variable in HOSMCController.fmu"):
        pack_ssp(ssd, built / "fmus", tmp_path / "unknown.ssp")


# --- reading what is wrong in an SSP 2.0 package ---------------------------------------------

BROKEN = [
    ("SystemStructure.ssd", 'version="2.0"', 'version="3.0"', "SSD version '3.0': SSP 1.0 and 2.0 are read"),
    ("SystemStructure.ssd", '<ssd:Connector name="F_meas" kind="input">', '<ssd:Connector name="F_meas" kind="in">',
     "connector controller.F_meas has kind 'in', not one of input, output"),
    ("SystemStructure.ssd", '<ssd:Connector name="F_meas" kind="input">', '<ssd:Connector name="F_meas">',
     "connector controller.F_meas has no kind attribute"),
    ("SystemStructure.ssd", '<ssd:Connector name="F_meas" kind="input"><ssc:Float64 unit="N" />',
     '<ssd:Connector name="F_meas" kind="input"><ssc:Float64 unit="N" /><ssc:Int32 />',
     "connector controller.F_meas has 2 types, at most one is allowed"),
    ("SystemStructure.ssd", '<ssd:Connector name="F_meas" kind="input"><ssc:Float64 unit="N" />',
     '<ssd:Connector name="F_meas" kind="input"><ssc:Float64 unit="N" /><ssd:Dimension size="3" />',
     "connector controller.F_meas is an array (ssd:Dimension); this reader takes scalar connectors"),
    ("SystemStructure.ssd", 'source="resources/HOSMCController.fmu"', '',
     "component 'controller' (this master runs FMU components) has no source attribute"),
    ("SystemStructure.ssd", 'startElement="plant" ', '', "a connection has no startElement attribute"),
    ("SystemStructure.ssd", '<ssd:ParameterBinding source="resources/fig3/HOSMC.ssv" />',
     '<ssd:ParameterBinding />', "component 'controller' has a parameter binding without source"),
    ("resources/fig3/HOSMC.ssv", '<ssv:Float64 value="0.01" unit="s" />', '<ssv:Float64 unit="s" />',
     "resources/fig3/HOSMC.ssv is invalid: parameter 'eps' has no value attribute"),
    ("resources/fig3/HOSMC.ssv", '<ssv:Float64 value="0.01" unit="s" />',
     '<ssv:Float64 value="0.01" unit="s" /><ssv:Int32 value="1" />',
     "resources/fig3/HOSMC.ssv is invalid: parameter 'eps' has 2 type elements, one is required"),
    ("resources/fig3/HOSMC.ssv", 'version="2.0"', 'version="2.1"',
     "resources/fig3/HOSMC.ssv is invalid: version '2.1' is not one of 1.0, 2.0"),
    ("resources/fig3/HOSMC.ssv", '<ssv:Parameters>', '<ssv:Parameters',
     "resources/fig3/HOSMC.ssv is invalid: not well-formed"),
]


@pytest.mark.parametrize("member, old, new, message", BROKEN, ids=[b[3][:40] for b in BROKEN])
def test_read_ssp_names_what_is_wrong_in_an_ssp2_package(fmi3, tmp_path, member, old, new, message):
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(fmi3 / "EHSForceControl.ssp") as source, zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == member:
                text = data.decode()
                assert old in text, (member, old)
                data = text.replace(old, new, 1).encode()
            target.writestr(item, data)
    with pytest.raises(SspError, match=re.escape(message)):
        read_ssp(broken)


# --- other engines ---------------------------------------------------------------------------

def test_libcosim_refuses_the_ssp2_packages_in_one_line_and_runs_the_ssp1_ones(built, fmi3):
    from ehsfmu.cosim.libcosim_engine import libcosim_available

    if not libcosim_available():
        pytest.skip("libcosimpy is not installed")

    def simulate(package):
        return subprocess.run([sys.executable, "-m", "ehsfmu.cli", "simulate", str(package), "--engine", "libcosim",
                               "--stop", "0.01"], capture_output=True, text=True, timeout=600)

    refused = simulate(fmi3 / "EHSForceControl.ssp")
    assert refused.returncode == 1 and refused.stderr.count("\n") == 1, refused.stderr[-2000:]
    assert "libcosim cannot load the package: A valid connector type was not found!" in refused.stderr
    # the SSP 1.0 copy passes its SSP reader; its FMI Library then refuses the FMI 3.0 FMUs
    refused = simulate(built / "ssp" / SSP1_COPIES["fmi3"] / "EHSForceControl.ssp")
    assert refused.returncode == 1 and refused.stderr.count("\n") == 1, refused.stderr[-2000:]
    assert "libcosim cannot load the package: Unsupported feature: Unsupported FMI version for FMU" in refused.stderr
    assert simulate(built / "ssp" / "native" / "EHSForceControl.ssp").returncode == 0


def test_the_ssp2_names_are_the_standards():
    assert SSP2_TYPES == {"Real": "Float64", "Integer": "Int32"}
    common = etree.parse(str(SCHEMAS / "SystemStructureCommon.xsd"))
    declared = {e.get("name") for e in common.iter("{http://www.w3.org/2001/XMLSchema}element")}
    assert {"Float64", "Int32", "Boolean", *SSP2_TYPES} <= declared
