"""Tier 3: every SSD carries the annotation OMSimulator needs to open it, and every package keeps it.

OMSimulator (OpenModelica's SSP engine) takes the kind of a system only from its own annotation on
the ``ssd:System``; without it, it stops at ``[NewSystem] internal error``. OMSimulator is not
installable here (its PyPI package downloads its binaries at install time), so these tests read
the SSDs as its source reads them (OMSimulator v3.0.0 and its master: ``Model::getSystemType``,
``Model::importFromSnapshot`` in ``src/OMSimulatorLib/Model.cpp``,
``SystemWC::importFromSSD_SimulationInformation`` and ``setSolverMethod`` in ``SystemWC.cpp``,
``Connector::getTypeString`` in ``Connector.cpp``, the names in ``ssd/Tags.cpp``): through
pugixml, by qualified names as written (``ssd:System``, ``oms:FixedStepMaster``) and by first
child of a name, not by namespace.
"""
from __future__ import annotations

import re
import shutil
import zipfile
from pathlib import Path

import pytest
from lxml import etree

from ehsfmu.build import EDITIONS, SSP1_COPIES
from ehsfmu.cosim.ssp import NS, SspError, pack_ssp, read_ssp

#: The URI OMSimulator declares for its prefix ``oms`` (``Snapshot.cpp``).
OMS_URI = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
#: The masters of a weakly coupled (co-simulation) system that ``SystemWC::setSolverMethod`` accepts.
OMS_MASTERS = ("oms-ma", "oms-mav", "oms-mav2")
#: The children of the SSD's root that ``Model::importFromSnapshot`` accepts ("wrong xml schema detected" else).
OMS_ROOT_CHILDREN = {"ssd:System", "ssd:Units", "ssd:Enumerations", "ssd:DefaultExperiment"}
#: The connector types ``Connector::getTypeString`` knows, for SSP 1.0 and 2.0 alike ("Failed to import
#: ssd:Connector:type" else).
OMS_CONNECTOR_TYPES = ("ssc:Real", "ssc:Integer", "ssc:Boolean", "ssc:String", "ssc:Enumeration", "ssc:Binary")

# The annotation as OMSimulator writes it (OMSimulator v3.0.0,
# testsuite/resources/importExportAllResources/SystemStructure.ssd), the last child of the system:
#   <ssd:Annotations>
#     <ssc:Annotation type="org.openmodelica">
#       <oms:Annotations>
#         <oms:SimulationInformation>
#           <oms:FixedStepMaster description="oms-ma" stepSize="0.001000" absoluteTolerance="0.000100"
#                                relativeTolerance="0.000100" />


def _qualified(element) -> str:
    """The element's name as written (prefix:local), which is what pugixml compares."""
    local = etree.QName(element).localname
    return f"{element.prefix}:{local}" if element.prefix else local


def _children(element, name: str) -> list:
    return [child for child in element if isinstance(child.tag, str) and _qualified(child) == name]


def _child(element, name: str):
    """pugixml's ``xml_node::child(name)``: the first child of that qualified name (None without one)."""
    found = _children(element, name) if element is not None else []
    return found[0] if found else None


def omsimulator_reading(document: bytes) -> dict:
    """What OMSimulator reads of an SSD, by its rules (see the module docstring).

    Returns the SSP ``version``, the root's ``unknown`` children, the ``master`` element
    (``oms:FixedStepMaster``, None if OMSimulator finds no kind of system), the URI bound to
    ``oms``, and each connector's ``types`` (qualified names of its children that name a type
    OMSimulator knows; an empty list is a connector it fails to import).
    """
    root = etree.fromstring(document)
    assert _qualified(root) == "ssd:SystemStructureDescription"
    system = _child(root, "ssd:System")
    master = None
    # Model::getSystemType: every ssd:Annotations of the system; of each, its first ssc:Annotation
    for annotations in _children(system, "ssd:Annotations"):
        annotation = _child(annotations, "ssc:Annotation")
        if annotation is None or annotation.get("type") != "org.openmodelica":
            continue
        for information in _children(_child(annotation, "oms:Annotations"), "oms:SimulationInformation"):
            found = _child(information, "oms:FixedStepMaster")
            if found is not None and found.get("description"):
                master = found
    connectors = {}
    for component in _children(_child(system, "ssd:Elements"), "ssd:Component"):
        for connector in _children(_child(component, "ssd:Connectors"), "ssd:Connector"):
            connectors[f"{component.get('name')}.{connector.get('name')}"] = \
                [_qualified(typed) for typed in connector if isinstance(typed.tag, str)
                 and _qualified(typed) in OMS_CONNECTOR_TYPES]
    return {"version": root.get("version"), "master": master, "oms": root.nsmap.get("oms"),
            "unknown": {_qualified(c) for c in root if isinstance(c.tag, str)} - OMS_ROOT_CHILDREN,
            "system_children": [_qualified(c) for c in system if isinstance(c.tag, str)],
            "connectors": connectors}


def _osp_step(document: bytes) -> float:
    (fixed,) = etree.fromstring(document).iterfind("ssd:DefaultExperiment//osp:FixedStepAlgorithm", NS)
    return float(fixed.get("baseStepSize"))


def _check_opens_in_omsimulator(document: bytes, where) -> float:
    """The checks every SSD and packed SSD passes; its master's step."""
    reading = omsimulator_reading(document)
    assert reading["version"] in ("1.0", "2.0"), where  # Model.cpp: v3.0.0 reads "1.0", its master also "2.0"
    assert reading["oms"] == OMS_URI and not reading["unknown"], where
    master = reading["master"]
    assert master is not None, f"{where}: OMSimulator finds no kind of system ([NewSystem] internal error)"
    assert master.get("description") == "oms-ma" and master.get("description") in OMS_MASTERS, where
    assert reading["system_children"][-1] == "ssd:Annotations", where  # where SSP 1.0 allows it
    for tolerance in ("absoluteTolerance", "relativeTolerance"):  # read with as_double, as the step
        assert float(master.get(tolerance)) > 0.0, (where, tolerance)
    step = float(master.get("stepSize"))
    assert step == _osp_step(document), where  # the step libcosim runs at, the DefaultExperiment's
    return step


def test_every_ssd_carries_omsimulators_fixed_step_master_at_the_packages_step(root):
    steps = {}
    for ssd in sorted((root / "ssp").glob("*.ssd")):
        steps[ssd.stem] = _check_opens_in_omsimulator(ssd.read_bytes(), ssd.name)
        assert omsimulator_reading(ssd.read_bytes())["version"] == "1.0"
    assert len(steps) == 8
    assert {stem for stem, step in steps.items() if step == 1e-3} == {"EHSForceControl_Sampled",
                                                                     "EHSForceControlHF_Sampled"}
    assert set(steps.values()) == {1e-4, 1e-3}


def test_without_the_annotation_or_in_the_wrong_place_the_checks_fail(root):
    import fmpy

    text = (root / "ssp" / "EHSForceControl.ssd").read_text()
    annotation = re.search(r"\n    <ssd:Annotations>.*?</ssd:Annotations>", text, re.S).group(0)
    assert 'type="org.openmodelica"' in annotation
    assert omsimulator_reading(text.replace(annotation, "").encode())["master"] is None
    renamed = text.replace('type="org.openmodelica"', 'type="org.modelica"')
    assert omsimulator_reading(renamed.encode())["master"] is None
    # first within the system instead of last: SSP 1.0's schema refuses it
    moved = text.replace(annotation, "").replace("    <ssd:Elements>", annotation.lstrip("\n") + "\n    <ssd:Elements>")
    schema = etree.XMLSchema(etree.parse(str(Path(fmpy.__file__).parent / "ssp" / "schema"
                                             / "SystemStructureDescription.xsd")))
    assert schema.validate(etree.fromstring(text.encode()))
    assert not schema.validate(etree.fromstring(moved.encode()))


def _ssd_of(package: Path) -> bytes:
    with zipfile.ZipFile(package) as archive:
        return archive.read("SystemStructure.ssd")


@pytest.mark.fmu
def test_every_package_keeps_the_annotation_valid_and_the_ssp1_ones_have_the_types_omsimulator_knows(
        root, built, fmi3):
    import fmpy

    schemas = {"1.0": Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd",
               "2.0": Path(__file__).with_name("data") / "ssp2" / "SystemStructureDescription.xsd"}
    schemas = {version: etree.XMLSchema(etree.parse(str(path))) for version, path in schemas.items()}
    folders = [*(built / "ssp" / folder for folder in EDITIONS.values()), built / "ssp" / SSP1_COPIES["fmi3"]]
    versions = {}
    for folder in folders:
        packages = sorted(folder.glob("*.ssp"))
        assert len(packages) == 8, folder
        for package in packages:
            where = package.relative_to(built)
            document = _ssd_of(package)
            step = _check_opens_in_omsimulator(document, where)
            assert read_ssp(package).step_size == step, where
            reading = omsimulator_reading(document)
            schema = schemas[reading["version"]]
            assert schema.validate(etree.fromstring(document)), (where, str(schema.error_log))
            # OMSimulator's reader knows the SSP 1.0 names only: it imports every connector of the SSP
            # 1.0 packages and fails on the SSP 2.0 ones' Float64 (their SSP 1.0 copies are for it)
            unknown = [name for name, types in reading["connectors"].items() if not types]
            assert len(reading["connectors"]) > 30 and bool(unknown) == (reading["version"] == "2.0"), where
            versions[where] = reading["version"]
    assert [w for w, version in versions.items() if version == "2.0"] == \
        [p.relative_to(built) for p in sorted(fmi3.glob("*.ssp"))]


@pytest.mark.fmu
def test_read_ssp_takes_the_step_from_the_oms_annotation_when_the_osp_one_is_missing(root, built, tmp_path):
    text = (root / "ssp" / "EHSForceControl.ssd").read_text()
    experiment = re.search(r"<ssd:DefaultExperiment [^>]*>.*?</ssd:DefaultExperiment>", text, re.S).group(0)
    assert "osp:FixedStepAlgorithm" in experiment and 'stepSize="1e-4"' in text

    def package(name, ssd_text):
        ssd = tmp_path / name / "EHSForceControl.ssd"
        ssd.parent.mkdir()
        ssd.write_text(ssd_text)
        shutil.copytree(root / "ssp" / "fig3", ssd.parent / "fig3")  # the scenario its bindings name
        return pack_ssp(ssd, built / "fmus", tmp_path / f"{name}.ssp")

    without_osp = text.replace(experiment, '<ssd:DefaultExperiment startTime="0" stopTime="10"/>')
    assert read_ssp(package("oms", without_osp.replace('stepSize="1e-4"', 'stepSize="5e-5"'))).step_size == 5e-5
    # both: libcosim's annotation is read first (the project's SSDs give both the same step)
    assert read_ssp(package("both", text.replace('stepSize="1e-4"', 'stepSize="5e-5"'))).step_size == 1e-4
    assert read_ssp(package("none", without_osp.replace(' stepSize="1e-4"', ""))).step_size is None
    with pytest.raises(SspError, match=re.escape("zero.ssp: oms:FixedStepMaster stepSize='0' is not a positive "
                                                 "step in seconds")):
        read_ssp(package("zero", without_osp.replace('stepSize="1e-4"', 'stepSize="0"')))
