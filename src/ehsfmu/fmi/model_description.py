"""FMI model descriptions: units, output dependencies, and the native edition's descriptions.

Both editions declare the same variables (:mod:`ehsfmu.models.interfaces`) with the same
units. pythonfmu 0.7.0 writes neither units nor output dependencies, and declares every
output ``initial="exact"`` with start 0: :func:`complete_model_description` adds a
``UnitDefinitions`` element with the SI base-unit exponents of every unit used, ``unit=``
on every real variable, and the true model structure:

- every output is calculated in initialization mode (a get there returns the value the end
  of initialization gives, :mod:`ehsfmu.fmi.adapter` and the native harness), so it is
  ``initial="calculated"`` (no start value) and an ``InitialUnknown`` whose dependencies are
  the inputs its value in initialization mode depends on (declared with the interface table,
  :meth:`ehsfmu.models.interfaces.Interface.initial_inputs`) and the FMU's parameters (all
  of them: conservative, no parameter dependency is hidden);
- no output depends directly on an input at a communication point (each is computed in
  ``doStep`` from the inputs set before it): ``Outputs`` with ``dependencies=""``;
- a ``DefaultExperiment`` with the stop time and step of the scenario the FMU is made for
  (:attr:`ehsfmu.models.interfaces.Interface.default_experiment`).

The native edition's FMI 2.0 description is written in pythonfmu's form and completed the
same way, so the two editions' descriptions differ only in the generation tool, the GUID and
the capability flags; its FMI 3.0 description declares the same structure by value reference.
"""
from __future__ import annotations

from xml.etree import ElementTree as ET

from ..models.interfaces import INTERFACES

__all__ = ["SI_UNITS", "complete_model_description", "fmi2_model_description", "LOG_CATEGORIES",
           "FMI3_TYPES", "FMI3_LOG_CATEGORIES", "fmi3_model_description", "fmi3_build_description"]

#: Exponents of (kg, m, s, A) for every unit the FMUs use (1 V = 1 kg m2 s-3 A-1).
SI_UNITS = {
    "N": (1, 1, -2, 0), "N/s": (1, 1, -3, 0), "N/s2": (1, 1, -4, 0), "N/s3": (1, 1, -5, 0),
    "V": (1, 2, -3, -1), "m": (0, 1, 0, 0), "m/s": (0, 1, -1, 0), "Pa": (1, -1, -2, 0),
    "m2": (0, 2, 0, 0), "m3": (0, 3, 0, 0), "m3/(s.V)": (-1, 1, 2, 1), "kg": (1, 0, 0, 0),
    "N.s/m": (1, 0, -1, 0), "N/m": (1, 0, -2, 0), "s": (0, 0, 1, 0), "1/s": (0, 0, -1, 0),
    "rad/s": (0, 0, -1, 0), "N.s": (1, 1, -1, 0), "V/N": (0, 1, -1, -1), "V/(N.s)": (0, 1, -2, -1),
    "1": (0, 0, 0, 0), "m3/(s.Pa)": (-1, 4, 1, 0), "Hz": (0, 0, -1, 0),
}


def complete_model_description(xml_text: bytes, units: dict[str, str]) -> bytes:
    """Add unit definitions, ``unit=`` attributes and the full ModelStructure."""
    root = ET.fromstring(xml_text)
    used = sorted(set(units.values()) - {""})
    unknown = [u for u in used if u not in SI_UNITS]
    if unknown:
        raise ValueError(f"no SI definition for unit(s) {unknown}")
    definitions = ET.Element("UnitDefinitions")
    for name in used:
        unit = ET.SubElement(definitions, "Unit", name=name)
        base = {k: str(v) for k, v in zip(("kg", "m", "s", "A"), SI_UNITS[name]) if v}
        ET.SubElement(unit, "BaseUnit", base)
    position = list(root).index(root.find("CoSimulation")) + 1
    if root.find("LogCategories") is not None:
        position = list(root).index(root.find("LogCategories"))
    root.insert(position, definitions)

    interface = INTERFACES[root.get("modelName")]
    if root.find("DefaultExperiment") is None:
        root.insert(list(root).index(root.find("ModelVariables")), _default_experiment(interface))

    variables = root.find("ModelVariables")
    index_of, outputs, parameters = {}, [], []
    for index, var in enumerate(variables.findall("ScalarVariable"), start=1):
        index_of[var.get("name")] = index
        real = var.find("Real")
        unit = units.get(var.get("name"), "")
        if real is not None and unit:
            real.set("unit", unit)
        if var.get("causality") == "output":
            var.set("initial", "calculated")
            for element in var:
                element.attrib.pop("start", None)
            outputs.append(var.get("name"))
        elif var.get("causality") == "parameter":
            parameters.append(index)
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for name in outputs:
            ET.SubElement(node, "Unknown", index=str(index_of[name]), dependencies="")
        node = ET.SubElement(structure, "InitialUnknowns")
        for name in outputs:
            knowns = sorted([index_of[n] for n in interface.initial_inputs(name)] + parameters)
            ET.SubElement(node, "Unknown", index=str(index_of[name]), dependencies=" ".join(map(str, knowns)))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)




def _default_experiment(interface) -> ET.Element:
    """``DefaultExperiment``: 0 to the scenario's stop time at its communication step."""
    stop, step = interface.default_experiment
    return ET.Element("DefaultExperiment", startTime="0.0", stopTime=repr(float(stop)), stepSize=repr(float(step)))


#: The log categories of every FMU of the project (pythonfmu's, kept by the native edition).
LOG_CATEGORIES = (("logStatusWarning", "Log messages with fmi2Warning status."),
                  ("logStatusDiscard", "Log messages with fmi2Discard status."),
                  ("logStatusError", "Log messages with fmi2Error status."),
                  ("logStatusFatal", "Log messages with fmi2Fatal status."),
                  ("logAll", "Log all messages."))


def _start_text(variable) -> str:
    if variable.type == "Boolean":
        return "true" if variable.start else "false"
    if variable.type == "Integer":
        return str(int(variable.start))
    return repr(float(variable.start))


def fmi2_model_description(interface, guid: str, generation_tool: str) -> bytes:
    """The FMI 2.0 co-simulation model description of a native FMU of ``interface``."""
    from datetime import datetime, timezone

    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": interface.name, "guid": guid, "generationTool": generation_tool,
        "generationDateAndTime": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "structured", "description": interface.description})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": interface.name, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false"})
    categories = ET.SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=name, description=description)
    variables = ET.SubElement(root, "ModelVariables")
    units = {}
    for reference, variable in enumerate(interface.variables()):
        attributes = {"name": variable.name, "valueReference": str(reference), "description": variable.description,
                      "causality": variable.causality, "variability": variable.variability}
        if variable.causality == "output":
            attributes["initial"] = "exact"
        scalar = ET.SubElement(variables, "ScalarVariable", attributes)
        ET.SubElement(scalar, variable.type, start=_start_text(variable))
        if variable.type == "Real":
            units[variable.name] = variable.unit
    ET.SubElement(root, "ModelStructure")
    return complete_model_description(ET.tostring(root, encoding="UTF-8", xml_declaration=True), units)


# ---- FMI 3.0 ----

#: The FMI 3.0 element of each variable type of the interfaces.
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}

#: The log categories of the FMI 3.0 FMUs: the names of :data:`LOG_CATEGORIES`, FMI 3.0 statuses.
FMI3_LOG_CATEGORIES = tuple((name, description.replace("fmi2", "fmi3")) for name, description in LOG_CATEGORIES)


def fmi3_model_description(interface, guid: str, generation_tool: str) -> bytes:
    """The FMI 3.0 co-simulation model description of a native FMU of ``interface``.

    The variables are those of :func:`fmi2_model_description` (same value references, names,
    descriptions, units and start values; Real is Float64, Integer Int32), plus the
    independent variable ``time`` that FMI 3.0 requires, with the first value reference after
    them (``len(interface.variables())``), and the same structure as
    :func:`complete_model_description` gives the FMI 2.0 FMUs: outputs ``initial="calculated"``,
    with no direct dependency (``Output dependencies=""``) and an ``InitialUnknown`` each, and
    the ``DefaultExperiment``.
    """
    from datetime import datetime, timezone

    variables = interface.variables()
    units = sorted({v.unit for v in variables if v.type == "Real" and v.unit} | {"s"})  # s: the unit of time
    unknown = [u for u in units if u not in SI_UNITS]
    if unknown:
        raise ValueError(f"no SI definition for unit(s) {unknown}")
    if any(v.name == "time" for v in variables):
        raise ValueError(f"{interface.name} has a variable named 'time', the name of the independent variable")

    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": interface.name, "instantiationToken": guid,
        "description": interface.description, "generationTool": generation_tool,
        "generationDateAndTime": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "structured"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": interface.name, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "canHandleVariableCommunicationStepSize": "true",
        "maxOutputDerivativeOrder": "0", "providesIntermediateUpdate": "false",
        "mightReturnEarlyFromDoStep": "false", "canReturnEarlyAfterIntermediateUpdate": "false",
        "hasEventMode": "false"})
    definitions = ET.SubElement(root, "UnitDefinitions")
    for name in units:
        unit = ET.SubElement(definitions, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in zip(("kg", "m", "s", "A"), SI_UNITS[name]) if v})
    categories = ET.SubElement(root, "LogCategories")
    for name, description in FMI3_LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=name, description=description)
    root.append(_default_experiment(interface))

    model_variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(model_variables, "Float64", {
        "name": "time", "valueReference": str(len(variables)), "causality": "independent",
        "variability": "continuous", "description": "simulation time", "unit": "s"})
    outputs = []
    for reference, variable in enumerate(variables):
        attributes = {"name": variable.name, "valueReference": str(reference), "description": variable.description,
                      "causality": variable.causality, "variability": variable.variability}
        if variable.type == "Real" and variable.unit:
            attributes["unit"] = variable.unit
        if variable.causality == "output":
            attributes["initial"] = "calculated"
            outputs.append((reference, variable.name))
        else:
            attributes["start"] = _start_text(variable)
        ET.SubElement(model_variables, FMI3_TYPES[variable.type], attributes)
    reference_of = {v.name: reference for reference, v in enumerate(variables)}
    parameters = [reference for reference, v in enumerate(variables) if v.causality == "parameter"]
    structure = ET.SubElement(root, "ModelStructure")
    for reference, _ in outputs:
        ET.SubElement(structure, "Output", valueReference=str(reference), dependencies="")
    for reference, name in outputs:
        knowns = sorted([reference_of[n] for n in interface.initial_inputs(name)] + parameters)
        ET.SubElement(structure, "InitialUnknown", valueReference=str(reference),
                      dependencies=" ".join(map(str, knowns)))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def fmi3_build_description(name: str, source_file_names) -> bytes:
    """``sources/buildDescription.xml`` of the FMI 3.0 FMU ``name``: its C files, flags and headers.

    One build configuration: the C99 files ``source_file_names`` (in ``sources/``), compiled
    with the flags of :data:`ehsfmu.fmi.native_edition.CFLAGS` and ``sources/`` as the include
    directory, linked with the C math library.
    """
    from .native_edition import CFLAGS

    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=name,
                                  description=f"the native FMU {name} (ehsfmu), IEEE arithmetic as written")
    files = ET.SubElement(configuration, "SourceFileSet", language="C99", compiler="",
                          compilerOptions=" ".join(f for f in CFLAGS if not f.startswith("-I")))
    for file_name in source_file_names:
        ET.SubElement(files, "SourceFile", name=str(file_name))
    ET.SubElement(files, "IncludeDirectory", name=".")
    ET.SubElement(configuration, "Library", name="m", external="true", description="the C math library (-lm)")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
