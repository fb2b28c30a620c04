"""Several systems on one scenario, side by side: the metrics of :mod:`ehsfmu.studies.metrics` per system.

Each SSP package is co-simulated through the same master with the same scenario,
step, stop time and overrides; a system that cannot run (a missing or broken package, a
folder given as a package, a parameter it does not have, an FMU failing) gets a row with its
error instead of ending the comparison.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import NamedTuple

from .controllers import controller_kind
from ..cosim.master import CoSimulationError, ParameterError
from .metrics import TrackingMetrics, tracking_metrics
from .pool import prepared
from ..cosim.ssp import SspError, read_ssp

__all__ = ["ComparisonRow", "check_package", "parse_system", "compare_systems", "comparison_markdown",
           "write_comparison"]

COLUMNS = ("max_error", "rms_error", "time_into_1pct", "peak_vin", "total_variation_vin")


class ComparisonRow(NamedTuple):
    """One system: its package, controller, and the metrics or the error that stopped it."""

    ssp: str
    controller: str
    metrics: TrackingMetrics | None
    error: str | None


def _controller_name(ssp) -> str:
    try:
        return controller_kind(read_ssp(ssp).component("controller").source).name
    except (SspError, ValueError):
        return "?"


def check_package(path) -> Path:
    """``path`` as a :class:`~pathlib.Path`, unless it is a folder: then an :class:`SspError` naming the
    packages it holds (a user who gives ``ssp/native`` means one of them)."""
    path = Path(path)
    if path.is_dir():
        held = sorted(p.name for p in path.glob("*.ssp"))
        listing = f"; it holds {', '.join(held[:4])}{', ...' if len(held) > 4 else ''}" if held else ""
        raise SspError(f"{path}: is a folder, not an SSP package (a .ssp file){listing}")
    return path


def parse_system(text: str) -> tuple[Path, dict]:
    """``PATH[@component.param=value,...]``: a package and the overrides of this one row."""
    path, _, extra = text.partition("@")
    overrides = {}
    for item in filter(None, (part.strip() for part in extra.split(","))):
        key, sep, value = item.partition("=")
        if not sep or "." not in key or not value:
            raise ValueError(f"{text!r}: expected PATH@component.param=value[,component.param=value...]")
        overrides[key.strip()] = value.strip()
    return Path(path), overrides


def compare_systems(ssps, scenario: str | None = None, step: float | None = None, stop: float | None = None,
                    overrides: dict | None = None, window: float = 2.0, log=None,
                    overrides_of=None) -> list[ComparisonRow]:
    """Co-simulate every package of ``ssps`` and compute its metrics.

    An entry of ``ssps`` is a path or ``(path, overrides)``; its overrides apply after
    the common ``overrides`` (or ``overrides_of(path)``, the common values of that package: a sensor
    condition's differ by controller), and the row's name shows them. Each package is prepared once per
    process (:func:`ehsfmu.studies.pool.prepared`) and stays so for later comparisons;
    :func:`ehsfmu.studies.pool.release_prepared` frees them.
    """
    rows = []
    for entry in ssps:
        ssp, own = (entry, {}) if isinstance(entry, (str, Path)) else entry
        name = Path(ssp).name + "".join(f" {k}={v}" for k, v in own.items())
        if log:
            log(f"co-simulating {name} ...")
        controller = _controller_name(ssp)
        try:
            check_package(ssp)
            common = overrides_of(Path(ssp)) if overrides_of is not None else overrides
            result = prepared(ssp, scenario).run(parameters={**(common or {}), **own}, step=step, stop=stop)
        except (CoSimulationError, ParameterError, SspError, ValueError) as error:
            rows.append(ComparisonRow(name, controller, None, " ".join(str(error).split())))
            continue
        metrics = tracking_metrics(result["time"], result["reference.F_ref"], result["plant.F"],
                                   result["controller.Vin"], window=window)
        rows.append(ComparisonRow(name, controller, metrics, None))
    return rows


def _cell(value: float) -> str:
    return "never" if math.isnan(value) else f"{value:.4g}"


def comparison_markdown(rows: list[ComparisonRow], window: float = 2.0) -> str:
    """The rows as a markdown table; failed systems show their error."""
    lines = [f"| system | controller | max \\|e\\| after {window:g} s [N] | RMS e after {window:g} s [N] "
             f"| time into ±1 % [s] | peak \\|Vin\\| [V] | TV of Vin after {window:g} s [V] |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for row in rows:
        if row.metrics is None:
            lines.append(f"| {row.ssp} | {row.controller} | failed: {row.error} | | | | |")
            continue
        cells = " | ".join(_cell(getattr(row.metrics, c)) for c in COLUMNS)
        lines.append(f"| {row.ssp} | {row.controller} | {cells} |")
    return "\n".join(lines) + "\n"


def write_comparison(rows: list[ComparisonRow], path: Path, window: float = 2.0) -> None:
    """Write the table as CSV (``.csv``) or markdown (any other suffix)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() != ".csv":
        path.write_text(comparison_markdown(rows, window))
        return
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["system", "controller", *COLUMNS, "error"])
        for row in rows:
            values = [getattr(row.metrics, c) for c in COLUMNS] if row.metrics else [""] * len(COLUMNS)
            writer.writerow([row.ssp, row.controller, *values, row.error or ""])
