"""What the tuning page exports: the run as CSV, the parameters as SSV, the package with the tuned set.

A tuned set becomes a scenario of a copy of the package: ``resources/<name>/`` holds one
SSV per component, as the package's other scenarios do (:mod:`ehsfmu.cosim.ssp`), with
the values of the scenario it was tuned from and the page's values over them. The
copy's SSD binds the new set (so an SSP engine that knows nothing of scenarios applies
it) and its default experiment carries the page's step and stop time, so that
``ehsfmu simulate COPY --scenario <name>`` and ``ehsfmu simulate COPY`` both repeat the
page's run. Values are written with :func:`repr`, which reads back to the same double.
"""
from __future__ import annotations

import io
import re
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ..cosim.results import file_sink
from ..cosim.ssp import SspError, read_ssp

__all__ = ["SCENARIO_NAME", "csv_bytes", "run_bytes", "ssv_text", "tuned_package"]

#: A scenario name: a folder name any tool accepts.
SCENARIO_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")

_SSV_TYPES = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer",
              "Enumeration": "Integer", "Boolean": "Boolean"}


def run_bytes(result: np.ndarray, suffix: str = ".csv") -> bytes:
    """The rows of a run as a file's bytes, CSV or (``suffix`` ``.parquet``) Parquet.

    Columns ``time,component.connector,...`` at full precision, as ``ehsfmu simulate --output``
    writes them; Parquet needs pyarrow (``ValueError`` naming the extra without it).
    """
    with tempfile.TemporaryDirectory(prefix="ehsfmu_app_") as folder:
        path = Path(folder) / f"run{suffix}"
        sink = file_sink(path)
        names = list(result.dtype.names)
        sink.open(names)
        plain = (result.view(np.float64).reshape(len(result), len(names)) if len(result)
                 else np.zeros((0, len(names))))
        sink.consume(np.arange(len(result)), plain)
        sink.close()
        return path.read_bytes()


def csv_bytes(result: np.ndarray) -> bytes:
    """The rows of a run as CSV (header ``time,component.connector,...``, full precision)."""
    return run_bytes(result, ".csv")


def _literal(kind: str, value) -> str:
    if kind == "Boolean":
        if isinstance(value, str):  # a value read from an SSV
            value = value.strip().lower() in ("1", "true")
        return "true" if value else "false"
    if kind == "Integer":
        return str(int(float(value)) if isinstance(value, str) else int(value))
    return repr(float(value))


def ssv_text(name: str, values: dict[str, tuple[str, object]], description: str = "") -> str:
    """An SSP 1.0 parameter set ``name``: ``values`` maps a parameter name to ``(type, value)``."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
             '                  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
             f'                  version="1.0" name={quoteattr(name)} description={quoteattr(description)}>',
             "  <ssv:Parameters>"]
    for parameter, (kind, value) in values.items():
        ssv_kind = _SSV_TYPES.get(kind, kind)
        lines.append(f"    <ssv:Parameter name={quoteattr(parameter)}><ssv:{ssv_kind} "
                     f"value={quoteattr(_literal(ssv_kind, value))}/></ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def check_scenario_name(name: str, existing=()) -> str:
    """``name`` stripped, if it is a new valid scenario name; ``ValueError`` otherwise."""
    if not isinstance(name, str):
        raise ValueError(f"scenario name {str(name)[:40]!r} is not text: allowed a letter, then up to 63 letters, "
                         "digits, '_' or '-'")
    name = name.strip()
    if not SCENARIO_NAME.fullmatch(name):
        raise ValueError(f"scenario name {name[:70]!r}: allowed a letter, then up to 63 letters, digits, '_' or '-'")
    if name in existing:
        raise ValueError(f"scenario name {name!r}: the package already has a scenario of that name")
    return name


def tuned_package(ssp_path, scenario: str | None, name: str, values: dict[str, tuple[str, object]],
                  step: float, stop: float) -> bytes:
    """A copy of the package with the tuned set as scenario ``name`` (module docstring).

    ``values`` maps ``component.variable`` to ``(type, value)``: every value the page runs
    with that differs from the scenario's. Raises ``ValueError`` for a bad name and
    :class:`SspError` if the copy does not read back as a valid package.
    """
    system = read_ssp(ssp_path, scenario)
    name = check_scenario_name(name, system.scenarios)
    chosen = system.scenario
    with zipfile.ZipFile(system.path) as archive:
        entries = {info.filename: archive.read(info) for info in archive.infolist()}
    ssd = entries["SystemStructure.ssd"].decode("utf-8")
    bound_files = _bound_files(ssd)
    written = {}
    for component in system.components:
        file = bound_files.get(component.name)
        tuned = {key.split(".", 1)[1]: v for key, v in values.items() if key.split(".", 1)[0] == component.name}
        if file is None:
            if tuned:
                raise SspError(f"{system.path.name}: component {component.name!r} has no parameter binding to "
                               "carry its tuned values")
            continue
        merged = {p: (kind, text) for p, (kind, text) in component.parameters.items()}
        merged.update(tuned)
        written[f"resources/{name}/{file}"] = ssv_text(
            name, merged, f"tuned from scenario {chosen or 'default'} of {system.path.name}").encode()
    if chosen is not None:  # the chosen scenario's other sets (other controllers' files) come along unchanged
        for entry, data in entries.items():
            if entry.startswith(f"resources/{chosen}/") and entry.endswith(".ssv"):
                written.setdefault(f"resources/{name}/{entry.split('/', 2)[2]}", data)
    entries["SystemStructure.ssd"] = _rebound_ssd(ssd, name, step, stop).encode("utf-8")
    entries.update(written)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for entry, data in entries.items():
            archive.writestr(entry, data)
    _check_reads_back(buffer.getvalue(), name)
    return buffer.getvalue()


def _bound_files(ssd: str) -> dict[str, str]:
    """Component name → file name of its parameter binding (``resources/<scenario>/<file>``)."""
    files = {}
    for match in re.finditer(r'<ssd:Component\s[^>]*name="([^"]+)".*?</ssd:Component>', ssd, re.S):
        binding = re.search(r'<ssd:ParameterBinding\s[^>]*source="resources/[^/"]+/([^/"]+)"', match.group(0))
        if binding:
            files[match.group(1)] = binding.group(1)
    return files


def _rebound_ssd(ssd: str, name: str, step: float, stop: float) -> str:
    ssd = re.sub(r'(<ssd:ParameterBinding\s[^>]*source=")resources/[^/"]+/', rf"\g<1>resources/{name}/", ssd)
    ssd = re.sub(r'(<ssd:DefaultExperiment\s[^>]*stopTime=")[^"]*"', rf'\g<1>{escape(repr(float(stop)))}"', ssd)
    # the step twice: libcosim's annotation (also what our master reads) and OMSimulator's
    step_text = escape(repr(float(step)))
    ssd = re.sub(r'(<osp:FixedStepAlgorithm\s[^>]*baseStepSize=")[^"]*"', rf'\g<1>{step_text}"', ssd)
    return re.sub(r'(<oms:FixedStepMaster\s[^>]*stepSize=")[^"]*"', rf'\g<1>{step_text}"', ssd)


def _check_reads_back(data: bytes, name: str) -> None:
    with tempfile.TemporaryDirectory(prefix="ehsfmu_app_") as folder:
        path = Path(folder) / "tuned.ssp"
        path.write_bytes(data)
        read_ssp(path, name)
        read_ssp(path)
