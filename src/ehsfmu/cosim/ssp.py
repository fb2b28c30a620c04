"""System Structure and Parameterization (SSP 1.0 and 2.0) packages: pack, read and resolve.

An ``.ssp`` is a zip archive with ``SystemStructure.ssd`` (components, connectors,
connections, default experiment) and ``resources/`` (the FMUs and the ``.ssv``
parameter sets).

Versions: SSP 1.0 defines components of FMI 1.0 and 2.0 only; SSP 2.0 adds FMI 3.0 and
its types (``Float64``, ``Int32``, ...), keeps the SSP 1.0 namespaces
(``http://ssp-standard.org/SSP1/...``) and accepts every SSP 1.0 file. The project's
SSDs and SSVs are written in SSP 1.0; :func:`pack_ssp` packs a package of FMI 3.0 FMUs
as SSP 2.0 (version ``2.0``, ``Float64`` for ``Real``, ``Int32`` for ``Integer``) and
all others as SSP 1.0, which every engine we know reads. Asked for SSP 1.0, it also packs
FMI 3.0 FMUs, with the SSP 1.0 files unchanged (``Real`` connectors carry ``Float64``
variables): a copy for the engines that load FMI 3.0 FMUs but read only SSP 1.0, or
only SSP 1.0's type names.

Reading an SSP 1.0 package goes through fmpy's SSD reader, which validates the SSD and
every referenced SSV against the SSP 1.0 schemas; fmpy reads no SSP 2.0, whose SSD and
SSVs are read here, with a clear error for every element or attribute that is missing
or unknown where this reader needs it. Either way :func:`read_ssp` returns the same
:class:`SystemDescription`, with the SSP 1.0 names of the types that have one (a
``Float64`` connector is ``Real``, an ``Int32`` one ``Integer``). The few things fmpy
does not keep (the default experiment, the fixed step, connector types) are read here.

The fixed step is a tool annotation, as SSP 1.0 has no field for it: Open Simulation
Platform's ``osp:FixedStepAlgorithm`` (in the default experiment, what libcosim reads) or
OpenModelica's ``oms:FixedStepMaster`` (on the system, what OMSimulator reads; it
takes the kind of system, a fixed-step master, only from there). The project's SSDs carry
both with the same step; where a package has both, the first is read (libcosim's).

Scenarios: every folder ``resources/<scenario>/`` of the package is a scenario, with
one parameter set per component, named after what it parameterizes
(``reference.ssv``, ``plant.ssv``, ``disturbance.ssv``, and ``HOSMC.ssv``, ``PIOBC.ssv``,
``PI.ssv`` for each kind of controller). Their parameters have the bare names of the
component's variables, so that any SSP tool applies them (libcosim does). The SSD's
component-level parameter bindings name the default scenario's files; choosing another
scenario replaces ``resources/<default>/`` by ``resources/<scenario>/`` in every
binding. A binding's ``prefix`` is prepended to the names of its parameter set, as
the SSP standard defines.
"""
from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

__all__ = ["SspError", "Connection", "Component", "SystemDescription", "SSP_VERSIONS", "SSP2_TYPES",
           "OMS_ANNOTATION_TYPE", "pack_ssp", "read_ssp", "read_parameter_file"]

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "https://opensimulationplatform.com/xsd/OspSystemStructure",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}

#: The ``type`` of OpenModelica's annotations (OMSimulator's ``org.openmodelica``).
OMS_ANNOTATION_TYPE = "org.openmodelica"

#: The SSP versions this module packs and reads.
SSP_VERSIONS = ("1.0", "2.0")

#: SSP 2.0 names of the SSP 1.0 types with the same value space (SSP 2.0, section 4:
#: Real and Float64 are IEEE 754 doubles, Integer and Int32 32-bit signed integers).
SSP2_TYPES = {"Real": "Float64", "Integer": "Int32"}
_SSP1_NAMES = {two: one for one, two in SSP2_TYPES.items()}

#: Connector and parameter types of SSP 1.0, and those SSP 2.0 adds (Clock: connectors only).
_TYPES = {"1.0": ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary"),
          "2.0": ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary", "Float64", "Float32",
                  "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Clock")}

#: Connector kinds of SSP 2.0 (SSP 1.0: the first six).
_KINDS = ("input", "output", "inout", "parameter", "calculatedParameter", "unspecified", "structuralParameter",
          "constant", "local")

# the SSDs' own prefixes in the packages rewritten here: OMSimulator matches the qualified names
# (ssd:System, oms:FixedStepMaster) as written, not the namespaces
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)


class SspError(ValueError):
    """The SSP package is missing, unreadable or inconsistent."""


@dataclass(frozen=True)
class Connection:
    """One signal connection ``start_element.start_connector -> end_element.end_connector``."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass
class Component:
    """A component: its FMU inside the package, connectors by kind, bound parameter values."""

    name: str
    source: str
    connectors: dict[str, str] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    parameters: dict[str, tuple[str, str]] = field(default_factory=dict)

    def connector_names(self, kind: str) -> list[str]:
        return [n for n, k in self.connectors.items() if k == kind]


@dataclass
class SystemDescription:
    """What a master needs of an SSP package, with the chosen scenario applied."""

    path: Path
    name: str
    components: list[Component]
    connections: list[Connection]
    start_time: float
    stop_time: float | None
    step_size: float | None
    scenario: str | None
    scenarios: list[str]

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise SspError(f"{self.path.name}: no component named {name!r} "
                       f"(components: {', '.join(c.name for c in self.components)})")


def pack_ssp(ssd: Path, fmu_dir: Path, target: Path, version: str | None = None) -> Path:
    """Pack ``ssd`` with the FMUs it references (from ``fmu_dir``) and every scenario beside it.

    A scenario is a folder beside the SSD holding ``.ssv`` files; it is packed as
    ``resources/<folder>/``.

    Parameters
    ----------
    ssd : Path
        An SSP 1.0 system structure description.
    fmu_dir : Path
        The folder of the FMUs its components name.
    target : Path
        The package to write (whole or not at all).
    version : {None, "1.0", "2.0"}
        SSP version of the package. By default SSP 2.0 if an FMU is an FMI 3.0 FMU (SSP
        1.0 does not define them), else SSP 1.0. For SSP 2.0 the SSD and the SSVs are
        written with version ``2.0`` and the SSP 2.0 names of their types (``SSP2_TYPES``).
        SSP 1.0 packs the SSD and the SSVs byte for byte whatever the FMUs: with FMI 3.0
        FMUs that is a copy for engines that read SSP 1.0 only, whose connector types
        are the SSP 1.0 names of the variables' types (``Real`` for ``Float64``).

    Raises
    ------
    SspError
        If an FMU is missing, the version is unknown, an FMI 3.0 variable behind a
        connector has a type SSP 1.0 cannot name (SSP 1.0 only), or a connector's type
        is not its FMU variable's type in that version.
    """
    root = ET.parse(ssd).getroot()
    sources = sorted({c.get("source") for c in root.iter(f"{{{NS['ssd']}}}Component")})
    fmus = {}
    for source in sources:
        fmus[source] = fmu_dir / Path(source).name
        if not fmus[source].is_file():
            raise SspError(f"{ssd.name}: component source {source} needs {fmus[source]}, which is not built")
    variables = {source: _fmu_variables(fmu) for source, fmu in fmus.items()}
    fmi3 = sorted(Path(source).name for source, (fmi_version, _) in variables.items() if fmi_version.startswith("3."))
    version = ("2.0" if fmi3 else "1.0") if version is None else version
    if version not in SSP_VERSIONS:
        raise SspError(f"{ssd.name}: SSP version {version!r} is not one of {', '.join(SSP_VERSIONS)}")
    if version == "2.0":
        _as_ssp2(root, {"ssc": ("Real", "Integer")})
    _check_connector_types(ssd.name, root, variables, version)
    target = Path(target)
    partial = target.with_name(f".{target.name}.{os.getpid()}.partial")
    try:
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            _write_xml(archive, "SystemStructure.ssd", ssd, root if version == "2.0" else None)
            for source in sources:
                archive.write(fmus[source], source)
            for ssv in sorted(ssd.parent.glob("*/*.ssv")):
                parameter_set = _as_ssp2(ET.parse(ssv).getroot(), {"ssv": ("Real", "Integer")}) \
                    if version == "2.0" else None
                _write_xml(archive, f"resources/{ssv.parent.name}/{ssv.name}", ssv, parameter_set)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    os.replace(partial, target)  # whole or not at all: a study reading the package meanwhile sees the old one
    return target


def _as_ssp2(root: ET.Element, renamed: dict[str, tuple[str, ...]]) -> ET.Element:
    """``root`` (an SSD or SSV) as SSP 2.0: version 2.0, the ``renamed`` types of each namespace by their SSP 2.0 names."""
    root.set("version", "2.0")
    for prefix, types in renamed.items():
        for kind in types:
            for element in root.iter(f"{{{NS[prefix]}}}{kind}"):
                element.tag = f"{{{NS[prefix]}}}{SSP2_TYPES[kind]}"
    return root


def _write_xml(archive: zipfile.ZipFile, name: str, source: Path, rewritten: ET.Element | None) -> None:
    if rewritten is None:
        archive.write(source, name)  # byte for byte
    else:
        archive.writestr(name, ET.tostring(rewritten, encoding="UTF-8", xml_declaration=True))


def _fmu_variables(fmu: Path) -> tuple[str, dict[str, str]]:
    """FMI version of ``fmu`` and the type of each of its variables (FMI 2.0: Real, ...; FMI 3.0: Float64, ...)."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            description = ET.fromstring(archive.read("modelDescription.xml"))
    except (zipfile.BadZipFile, KeyError, ET.ParseError) as error:
        raise SspError(f"{fmu}: not an FMU with a readable modelDescription.xml ({error})") from None
    fmi_version = description.get("fmiVersion", "")
    variables = description.find("ModelVariables")
    types = {}
    for variable in variables if variables is not None else ():
        if fmi_version.startswith("2."):  # <ScalarVariable name=...><Real .../></ScalarVariable>
            typed = [child.tag for child in variable if child.tag != "Annotations"]
            types[variable.get("name")] = typed[0] if typed else ""
        else:  # <Float64 name=... />
            types[variable.get("name")] = variable.tag
    return fmi_version, types


def _check_connector_types(ssd_name: str, root: ET.Element, variables: dict, version: str) -> None:
    """Every typed connector of a component carries its FMU variable's type, named as in SSP ``version``.

    In SSP 1.0 a connector of an FMI 3.0 variable carries the SSP 1.0 type of the same value
    space (``Real`` for ``Float64``, ``Integer`` for ``Int32``); a variable whose type has no
    SSP 1.0 twin (``Float32``, ``UInt8``, ...) cannot be a connector there, typed or not.
    """
    for component in root.iter(f"{{{NS['ssd']}}}Component"):
        fmi_version, types = variables[component.get("source")]
        fmi3 = fmi_version.startswith("3.")
        for connector in component.findall("ssd:Connectors/ssd:Connector", NS):
            name = connector.get("name")
            declared = _connector_type(connector, version)
            if name not in types:
                raise SspError(f"{ssd_name}: connector {component.get('name')}.{name} has no variable "
                               f"in {Path(component.get('source')).name}")
            if version == "2.0":
                expected = types[name] if fmi3 else SSP2_TYPES.get(types[name], types[name])
            else:
                expected = _SSP1_NAMES.get(types[name], types[name]) if fmi3 else types[name]
                if expected not in _TYPES["1.0"]:
                    raise SspError(f"{ssd_name}: connector {component.get('name')}.{name}: its variable in "
                                   f"{Path(component.get('source')).name} is {types[name]} (FMI {fmi_version}), "
                                   "which SSP 1.0 has no type for: pack it as SSP 2.0")
            if declared is not None and declared != expected:
                raise SspError(f"{ssd_name}: connector {component.get('name')}.{name} is {declared} in SSP "
                               f"{version}, but its variable in {Path(component.get('source')).name} is "
                               f"{types[name]} (FMI {fmi_version})")


def _connector_type(connector: ET.Element, version: str) -> str | None:
    """The type element's name of a connector (None if it has none), as written."""
    kinds = [kind for kind in _TYPES[version] if connector.find(f"ssc:{kind}", NS) is not None]
    return kinds[0] if kinds else None


def _read_parameter_values(archive_path: Path, resource: str) -> dict[str, tuple[str, str]]:
    """An SSP 1.0 parameter set through fmpy's reader (validated against the SSP 1.0 schema)."""
    from fmpy.ssp.ssd import read_ssv

    try:
        parameter_set = read_ssv(str(archive_path), resource=resource)
    except KeyError:
        raise SspError(f"{archive_path.name}: parameter set {resource} is not in the package") from None
    except Exception as error:  # fmpy reports schema violations as a plain Exception
        raise SspError(f"{archive_path.name}: {resource} is invalid: {error}") from None
    return {p.name: (p.type, p.value) for p in parameter_set.parameters}


def _read_parameter_values_2(archive_path: Path, resource: str) -> dict[str, tuple[str, str]]:
    """An SSP 2.0 (or 1.0) parameter set: ``{name: (type, value)}``, types by their SSP 1.0 names where they have one."""
    invalid = f"{archive_path.name}: {resource} is invalid"
    try:
        with zipfile.ZipFile(archive_path) as archive:
            root = ET.fromstring(archive.read(resource))
    except KeyError:
        raise SspError(f"{archive_path.name}: parameter set {resource} is not in the package") from None
    except ET.ParseError as error:
        raise SspError(f"{invalid}: {error}") from None
    return _parameter_set_values(root, invalid)


def _parameter_set_values(root: ET.Element, invalid: str) -> dict[str, tuple[str, str]]:
    """The parameters of a parsed ``ssv:ParameterSet`` (SSP 1.0 or 2.0): ``{name: (type, value)}``.

    ``invalid`` begins every error message (it names the file).
    """
    if root.tag != f"{{{NS['ssv']}}}ParameterSet":
        raise SspError(f"{invalid}: its root is not an ssv:ParameterSet")
    if root.get("version") not in SSP_VERSIONS:
        raise SspError(f"{invalid}: version {root.get('version')!r} is not one of {', '.join(SSP_VERSIONS)}")
    values = {}
    for parameter in root.findall("ssv:Parameters/ssv:Parameter", NS):
        name = _required(parameter, "name", f"{invalid}: a parameter")
        typed = [child for child in parameter if child.tag in {f"{{{NS['ssv']}}}{kind}" for kind in _TYPES["2.0"]}]
        if len(typed) != 1:
            raise SspError(f"{invalid}: parameter {name!r} has {len(typed)} type elements, one is required")
        kind = typed[0].tag.split("}", 1)[1]
        values[name] = (_SSP1_NAMES.get(kind, kind), _required(typed[0], "value", f"{invalid}: parameter {name!r}"))
    return values


def read_parameter_file(path: str | Path) -> dict[str, str]:
    """The values of a standalone SSV parameter set whose names are ``component.variable``.

    The file is an ``ssv:ParameterSet`` of SSP 1.0 (or 2.0) holding values for any number of
    components, each parameter named ``component.variable`` as ``--set`` names it (what
    ``ehsfmu tune --output`` and the tuning page's export write). Returns
    ``{"component.variable": value_text}`` in file order, the text as the file spells it (a run
    converts it to the variable's FMI type, as it does a ``--set`` value).

    Raises
    ------
    SspError
        One line naming the file: missing or unreadable, not XML, not a parameter set of SSP 1.0 or
        2.0, a parameter without exactly one typed value, or a name that is not ``component.variable``.
    """
    path = Path(path)
    invalid = f"{path}: not a parameter set file"
    try:
        root = ET.fromstring(path.read_bytes())
    except FileNotFoundError:
        raise SspError(f"{path}: no such parameter set file") from None
    except IsADirectoryError:
        raise SspError(f"{path}: is a folder, not a parameter set file (.ssv)") from None
    except OSError as error:
        raise SspError(f"{path}: cannot be read: {error.strerror or error}") from None
    except ET.ParseError as error:
        raise SspError(f"{invalid}: not XML ({error})") from None
    values = {}
    for name, (_, value) in _parameter_set_values(root, invalid).items():
        component, dot, variable = name.partition(".")
        if not (dot and component and variable):
            raise SspError(f"{path}: parameter {name!r} is not named component.variable")
        values[name] = value
    return values


def _required(element: ET.Element, attribute: str, where: str) -> str:
    value = element.get(attribute)
    if value is None:
        raise SspError(f"{where} has no {attribute} attribute")
    return value


def read_ssp(path: str | Path, scenario: str | None = None) -> SystemDescription:
    """Read and validate an SSP package; apply scenario ``scenario`` (default: the SSD's bindings).

    SSP 1.0 and 2.0 packages give the same description: types have their SSP 1.0 names
    where they have one (see the module docstring).

    Raises
    ------
    SspError
        If the file is missing or not an SSP, if the SSD or an SSV violates the SSP 1.0
        schema (SSP 1.0) or lacks what is read here (SSP 2.0), if a connection names an
        unknown connector, or the scenario does not exist.
    """
    path = Path(path)
    names, root = _open_package(path)
    version = root.get("version")
    name, read_parameter_set = _validated(path, root, version)
    scenarios = sorted({n.split("/")[1] for n in names
                        if n.startswith("resources/") and n.endswith(".ssv") and n.count("/") == 2})
    system = root.find("ssd:System", NS)
    default_scenario = _bound_scenario(path, system)
    chosen = scenario or default_scenario
    if scenario is not None and scenario not in scenarios:
        raise SspError(f"{path.name}: no scenario {scenario!r} (scenarios: {', '.join(scenarios) or 'none'})")

    def parameter_set(source: str) -> dict:
        # a binding of the SSD's own scenario reads the same file of the chosen one
        if default_scenario and chosen and source.startswith(f"resources/{default_scenario}/"):
            source = f"resources/{chosen}/" + source.split("/", 2)[2]
        return read_parameter_set(path, source)

    components = [_component(path, element, version, names, parameter_set)
                  for element in system.findall("ssd:Elements/ssd:Component", NS)]
    known = {c.name: c for c in components}
    connections = [_connection(path, element, known)
                   for element in system.findall("ssd:Connections/ssd:Connection", NS)]
    start, stop, step = _default_experiment(path, root)
    return SystemDescription(path=path, name=name or system.get("name"), components=components,
                             connections=connections, start_time=start, stop_time=stop, step_size=step,
                             scenario=chosen, scenarios=scenarios)


def _open_package(path: Path) -> tuple[list[str], ET.Element]:
    """The package's member names and its parsed SSD."""
    if not path.is_file():
        raise SspError(f"{path}: no such SSP file")
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            ssd_xml = archive.read("SystemStructure.ssd")
    except zipfile.BadZipFile:
        raise SspError(f"{path}: not an SSP package (not a zip archive)") from None
    except KeyError:
        raise SspError(f"{path}: no SystemStructure.ssd in the package") from None
    try:
        return names, ET.fromstring(ssd_xml)
    except ET.ParseError as error:
        raise SspError(f"{path.name}: SystemStructure.ssd is not XML: {error}") from None


def _validated(path: Path, root: ET.Element, version: str | None):
    """The SSD validated for its SSP version: its name and the reader of that version's parameter sets."""
    if version == "1.0":
        from fmpy.ssp.ssd import read_ssd

        try:
            return read_ssd(str(path), validate=True).name, _read_parameter_values
        except Exception as error:
            raise SspError(f"{path.name}: {error}") from None
    if version == "2.0":
        return _check_ssd_2(path, root), _read_parameter_values_2
    raise SspError(f"{path.name}: SSD version {version!r}: SSP {' and '.join(SSP_VERSIONS)} are read")


def _bound_scenario(path: Path, system: ET.Element) -> str | None:
    """The scenario folder the SSD's parameter bindings refer to (at most one), or None."""
    bound = {b.get("source") for b in system.iter(f"{{{NS['ssd']}}}ParameterBinding") if b.get("source")}
    folders = {source.split("/")[1] for source in bound if source.startswith("resources/") and source.count("/") == 2}
    if len(folders) > 1:
        raise SspError(f"{path.name}: the parameter bindings refer to more than one scenario "
                       f"({', '.join(sorted(folders))})")
    return next(iter(folders), None)


def _component(path: Path, element: ET.Element, version: str, names: list[str], parameter_set) -> Component:
    """One component: its source, connectors with their types, and the values its bindings give."""
    component = Component(name=element.get("name"), source=element.get("source"))
    if component.source not in names:
        raise SspError(f"{path.name}: component {component.name!r} source {component.source} "
                       "is not in the package")
    for connector in element.findall("ssd:Connectors/ssd:Connector", NS):
        component.connectors[connector.get("name")] = connector.get("kind")
        kind = _connector_type(connector, version)
        if kind is not None:
            component.types[connector.get("name")] = _SSP1_NAMES.get(kind, kind)
    for binding in element.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        source = binding.get("source")
        if source is None:
            raise SspError(f"{path.name}: component {component.name!r} has a parameter binding without "
                           "source (inline parameter values): bind a parameter set file")
        prefix = binding.get("prefix") or ""
        for parameter, value in parameter_set(source).items():
            component.parameters[prefix + parameter] = value
    return component


def _connection(path: Path, element: ET.Element, known: dict[str, Component]) -> Connection:
    """One connection, checked: known components, an output to an input, the same type at both ends."""
    connection = Connection(element.get("startElement"), element.get("startConnector"),
                            element.get("endElement"), element.get("endConnector"))
    transformation = element.find("ssc:LinearTransformation", NS)
    if transformation is None:
        transformation = element.find("ssd:LinearTransformation", NS)
    if transformation is not None:
        connection = Connection(*[getattr(connection, f) for f in
                                  ("start_element", "start_connector", "end_element", "end_connector")],
                                factor=float(transformation.get("factor", 1.0)),
                                offset=float(transformation.get("offset", 0.0)))
    named = (f"{connection.start_element}.{connection.start_connector}"
             f" -> {connection.end_element}.{connection.end_connector}")
    for end, connector, kinds in ((connection.start_element, connection.start_connector, ("output",)),
                                  (connection.end_element, connection.end_connector, ("input",))):
        if end not in known:
            raise SspError(f"{path.name}: connection {named} names unknown component {end!r}")
        if known[end].connectors.get(connector) not in kinds:
            raise SspError(f"{path.name}: connection {named}: {end} has no {kinds[0]} connector {connector!r}")
    start_type = known[connection.start_element].types.get(connection.start_connector)
    end_type = known[connection.end_element].types.get(connection.end_connector)
    if start_type and end_type and start_type != end_type:
        raise SspError(f"{path.name}: connection {connection.start_element}.{connection.start_connector}"
                       f" ({start_type}) -> {connection.end_element}.{connection.end_connector} "
                       f"({end_type}) connects different types")
    return connection


def _default_experiment(path: Path, root: ET.Element) -> tuple[float, float | None, float | None]:
    """Start time, stop time (0, None without a DefaultExperiment) and fixed step (None without one) of the SSD.

    The step is that of the ``osp:FixedStepAlgorithm`` annotation of the DefaultExperiment or,
    without one, of the system's ``oms:FixedStepMaster`` (see the module docstring).
    """
    experiment = root.find("ssd:DefaultExperiment", NS)
    start, stop = 0.0, None
    if experiment is not None:
        start = float(experiment.get("startTime", 0.0))
        stop = float(experiment.get("stopTime")) if experiment.get("stopTime") else None
    osp = experiment.find(".//osp:FixedStepAlgorithm", NS) if experiment is not None else None
    osp_step = _step_attribute(path, osp, "osp:FixedStepAlgorithm", "baseStepSize")
    if osp_step is not None:
        return start, stop, osp_step
    return start, stop, _step_attribute(path, _oms_fixed_step_master(root), "oms:FixedStepMaster", "stepSize")


def _step_attribute(path: Path, element: ET.Element | None, what: str, attribute: str) -> float | None:
    """The step ``attribute`` of an annotation's ``element`` in seconds (None without one); a positive number."""
    text = element.get(attribute) if element is not None else None
    if not text:
        return None
    try:
        step = float(text)
    except ValueError:
        step = math.nan
    if not (math.isfinite(step) and step > 0.0):
        raise SspError(f"{path.name}: {what} {attribute}={text!r} is not a positive step in seconds")
    return step


def _oms_fixed_step_master(root: ET.Element) -> ET.Element | None:
    """The ``oms:FixedStepMaster`` element of an SSD's top system (None without one), where OMSimulator reads it.

    OMSimulator reads the kind of a system and its master's step from the system's
    ``ssd:Annotations``: its first ``ssc:Annotation``, of type ``org.openmodelica``, holding
    ``oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster`` (``description="oms-ma"``,
    ``stepSize``; OMSimulator's ``Model::getSystemType`` and
    ``SystemWC::importFromSSD_SimulationInformation``).
    """
    annotation = root.find("ssd:System/ssd:Annotations/ssc:Annotation", NS)
    if annotation is None or annotation.get("type") != OMS_ANNOTATION_TYPE:
        return None
    return annotation.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)


def _check_ssd_2(path: Path, root: ET.Element) -> str:
    """What the reader needs of an SSP 2.0 SSD is there and known (fmpy validates only SSP 1.0); its name."""
    where = f"{path.name}: SystemStructure.ssd"
    if root.tag != f"{{{NS['ssd']}}}SystemStructureDescription":
        raise SspError(f"{where}: its root is not an ssd:SystemStructureDescription")
    name = _required(root, "name", where)
    system = root.find("ssd:System", NS)
    if system is None:
        raise SspError(f"{where} has no ssd:System")
    for component in system.findall("ssd:Elements/ssd:Component", NS):
        label = _required(component, "name", f"{where}: a component")
        _required(component, "source", f"{where}: component {label!r} (this master runs FMU components)")
        for connector in component.findall("ssd:Connectors/ssd:Connector", NS):
            connector_name = _required(connector, "name", f"{where}: a connector of {label!r}")
            kind = _required(connector, "kind", f"{where}: connector {label}.{connector_name}")
            if kind not in _KINDS:
                raise SspError(f"{where}: connector {label}.{connector_name} has kind {kind!r}, not one of "
                               f"{', '.join(_KINDS)}")
            if connector.find("ssd:Dimension", NS) is not None:
                raise SspError(f"{where}: connector {label}.{connector_name} is an array (ssd:Dimension); "
                               "this reader takes scalar connectors")
            typed = [child.tag for child in connector if child.tag.startswith(f"{{{NS['ssc']}}}")]
            if len(typed) > 1:
                raise SspError(f"{where}: connector {label}.{connector_name} has {len(typed)} types, at most "
                               "one is allowed")
    for connection in system.findall("ssd:Connections/ssd:Connection", NS):
        for attribute in ("startElement", "startConnector", "endElement", "endConnector"):
            _required(connection, attribute, f"{where}: a connection")
    return name
