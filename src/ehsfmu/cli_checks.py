"""What the command line checks before any run: one rule for every command.

A mistake the arguments show (a step that does not divide the run, an output interval that
is not a whole multiple of the step, a scenario or parameter the package does not have, a
tuning range outside the parameter's declared range, an unknown sensor condition) is a
:class:`UsageError`: exit status 2 and one line, before anything runs, with the nearest valid
value where there is one.

The nearest steps offered are numbers of two significant digits (2.5e-4, 3.2e-4) that divide
the run exactly (to 1e-9 relative, the master's tolerance): a user types those.
"""
from __future__ import annotations

import math
from pathlib import Path

from .models.parameters import check_value

__all__ = ["UsageError", "nearest_steps", "check_grid", "check_output_interval", "check_scenario",
           "check_known_parameters", "check_tuning_ranges", "sensor_values", "MAX_STEPS"]

#: The most steps of one run (the master's limit, :data:`ehsfmu.cosim.master.MAX_STEPS`).
MAX_STEPS = 10 ** 9


class UsageError(ValueError):
    """A bad combination of arguments found after parsing: exit status 2, as argparse's own errors."""


def _divides(span: float, h: float) -> bool:
    n = round(span / h)
    return n >= 1 and abs(n * h - span) <= 1e-9 * max(1.0, span)


def nearest_steps(span: float, h: float, also=()) -> tuple[float | None, float | None]:
    """The nearest steps below and above ``h`` of two significant digits dividing ``span`` and each of ``also``."""
    spans = (span, *also)
    exponent = math.floor(math.log10(h))
    candidates = sorted({float(f"{m}e{e}") for e in range(exponent - 3, exponent + 1) for m in range(10, 100)})
    fitting = [c for c in candidates if c > 0 and all(_divides(s, c) for s in spans)]
    below = max((c for c in fitting if c < h), default=None)
    above = min((c for c in fitting if c > h and c <= min(spans)), default=None)
    return below, above


def _either(below, above) -> str:
    found = [f"{v:g}" for v in (below, above) if v is not None]
    return " or ".join(found)


def check_grid(h: float, t0: float, t_end: float, option: str = "--step", also=()) -> None:
    """``h`` must be a whole fraction of the run ``t_end - t0`` (and of each span of ``also``), at most 1e9 steps."""
    span = t_end - t0
    if not (math.isfinite(span) and span > 0):
        raise UsageError(f"--stop {t_end:g}: must be after the start time {t0:g} s")
    if h > span:
        raise UsageError(f"{option} {h:g} exceeds the run of {span:g} s: the run would have no step")
    if span / h > MAX_STEPS:
        raise UsageError(f"{option} {h:g} in a run of {span:g} s is {span / h:.3g} steps: allowed at most "
                         f"{MAX_STEPS:.0e} steps per run, a step of at least {span / MAX_STEPS:g} s")
    for length in (span, *also):
        if not _divides(length, h):
            below, above = nearest_steps(span, h, also)
            offer = f": give a step that divides it, e.g. {_either(below, above)}" if below or above else ""
            whole = round(span / h) * h + t0
            stop = f" (or --stop {whole:.12g})" if length == span and round(span / h) >= 1 else ""
            raise UsageError(f"{option} {h:g}: the run of {length:g} s is not a whole number of steps of {h:g} s "
                             f"({length / h:.6g}){offer}{stop}")


def check_output_interval(h: float, n: int, interval: float) -> int:
    """The number of steps between recorded rows; a UsageError naming the nearest valid intervals otherwise."""
    ratio = interval / h
    every = round(ratio)
    if every >= 1 and abs(ratio - every) <= 1e-9 * max(1.0, ratio) and n % every == 0:
        return every
    lower = max(1, math.floor(ratio))
    while n % lower:
        lower -= 1
    upper = next((k for k in range(max(1, math.ceil(ratio)), n + 1) if n % k == 0), None)
    offer = _either(lower * h, upper * h if upper is not None and upper != lower else None)
    if every >= 1 and abs(ratio - every) <= 1e-9 * max(1.0, ratio):
        raise UsageError(f"--output-interval {interval:g} does not divide the run ({n} steps of {h:g} s, "
                         f"{n * h:g} s): the final state would not be recorded; give a divisor of it, e.g. {offer}")
    raise UsageError(f"--output-interval {interval:g} is not a whole multiple of the step {h:g} s "
                     f"({ratio:.6g} steps): e.g. {offer}")


def check_scenario(ssp, scenario: str | None) -> None:
    """A scenario the package does not have: a UsageError listing those it has."""
    if scenario is None:
        return
    from .cosim.ssp import SspError, read_ssp

    try:
        scenarios = read_ssp(ssp).scenarios
    except (SspError, OSError, ValueError):
        return  # the run's own opening reports a bad package
    if scenario not in scenarios:
        raise UsageError(f"--scenario {scenario}: {Path(ssp).name}: no scenario {scenario!r} "
                         f"(scenarios: {', '.join(scenarios) or 'none'})")


def check_known_parameters(ssp, values: dict, option: str = "--set") -> None:
    """Every name a parameter or input of the package, every value of its type (and within a range the model
    description declares). A value the FMU itself refuses stays the run's error (exit status 1)."""
    if not values:
        return
    from .cosim.master import ParameterError
    from .studies.pool import prepared

    try:
        checked = prepared(ssp, None).check(dict(values))
    except ParameterError as error:
        raise UsageError(f"{option} {error}") from None
    declared = _declared_ranges(ssp)
    for key, value in checked.items():
        if key in declared:
            try:
                check_value(key.split(".", 1)[1], value, declared[key])
            except ValueError as error:
                raise UsageError(f"{option} {key.split('.', 1)[0]}.{error}") from None


def _declared_ranges(ssp) -> dict:
    """``{"component.variable": field metadata}`` of the package's parameters whose FMU has a parameter dataclass."""
    from .cosim.ssp import read_ssp
    from .models.interfaces import INTERFACES

    found = {}
    for component in read_ssp(ssp).components:
        interface = INTERFACES.get(Path(component.source).stem)
        for variable in interface.variables() if interface is not None else ():
            if variable.causality == "parameter" and variable.meta is not None:
                found[f"{component.name}.{variable.name}"] = variable.meta
    return found


def _controls(ssp, system):
    from .app.session import controls_of

    return controls_of(ssp, system.tunables)


def check_tuning_ranges(ssps, bounds) -> None:
    """Each tuned range ``LOW:HIGH`` within the parameter's declared range in every package, as the page checks it."""
    from .app.session import range_of
    from .studies.pool import prepared

    for ssp in dict.fromkeys(ssps):
        controls = {control.key: control for control in _controls(ssp, prepared(ssp, None))}
        for bound in bounds:
            control = controls.get(bound.name)
            if control is None:
                continue  # not a parameter of the package: the tuner's own check names it
            try:
                range_of(control, f"{bound.low!r}:{bound.high!r}")
            except ValueError as error:
                raise UsageError(f"--param ({Path(ssp).name}) {error}") from None


def sensor_values(ssp, name: str, seed: int | None = None) -> dict:
    """The ``component.parameter`` values of the sensor condition ``name`` for the package ``ssp``.

    The condition's ``sensor.*`` values, and the controller's ``sensor_noise`` and
    ``measurement_delay`` where its FMU declares them (the caller's ``--set`` values go after them).
    A package without a ``sensor`` component, or an unknown name: a UsageError.
    """
    from .cosim.ssp import SspError, read_ssp
    from .studies.sensors import SENSOR_CONDITIONS

    condition = SENSOR_CONDITIONS.get(name)
    if condition is None:
        raise UsageError(f"--sensor {name}: unknown condition; known are {', '.join(SENSOR_CONDITIONS)}")
    try:
        system = read_ssp(ssp)
    except (SspError, OSError, ValueError):
        return {}  # the run's own opening reports a bad package
    components = {component.name for component in system.components}
    if "sensor" not in components:
        raise UsageError(f"--sensor {name}: {Path(ssp).name} has no sensor component (components: "
                         f"{', '.join(sorted(components))})")
    from .studies.pool import prepared

    declared = {tunable.key for tunable in prepared(ssp, None).tunables}
    return {key: value for key, value in condition.settings(seed).items() if key in declared}
