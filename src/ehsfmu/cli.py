"""Command line: ``ehsfmu build | simulate | compare | sweep | tune | figures | convergence | robustness | app``.

Every user error (bad argument, unknown parameter, invalid value, missing or broken
package, an FMU failing during the run) ends the program with exit status 2 (usage)
or 1 (run) and one line on stderr; the rows computed before a run failed are still
written to the requested CSV. Output names are checked before anything runs.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
from pathlib import Path

__all__ = ["main"]

DEFAULT_SSP = Path("ssp") / "EHSForceControl.ssp"
#: Where each edition's packages are (``ehsfmu.build.EDITIONS``).
EDITION_FOLDERS = {"native": Path("ssp") / "native", "pythonfmu": Path("ssp"), "fmi3": Path("ssp") / "fmi3"}


#: What ``simulate --output`` writes by suffix, and the formats ``--plot`` draws.
OUTPUT_SUFFIXES = {".csv": "CSV", ".parquet": "Parquet"}
PLOT_SUFFIXES = {".png": "PNG", ".pdf": "PDF", ".svg": "SVG"}
#: A number with a leading minus in any notation, which argparse would take for an option (``-1e-4``).
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$", re.IGNORECASE)


from .cli_checks import (UsageError, check_grid, check_known_parameters, check_output_interval, check_scenario,
                         check_tuning_ranges)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _attach_negative_values(argv: list[str]) -> list[str]:
    """``--step -1e-4`` as ``--step=-1e-4``, so that the option's own check reports the value.

    argparse reads a token such as ``-1e-4`` as an unknown option and answers "expected one
    argument"; no option of ehsfmu is spelt like a number.
    """
    out = []
    for token in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NEGATIVE_NUMBER.match(token):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def _check_file_name(option: str, path: Path | None, formats: dict[str, str]) -> None:
    """Refuse an output name before anything runs: a folder, or a suffix with no format."""
    if path is None:
        return
    *others, last = formats
    suffixes = f"{', '.join(others)} or {last}" if others else last
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder; name a file ending in {suffixes}")
    if path.suffix.lower() not in formats:
        found = f"unknown suffix {path.suffix!r}" if path.suffix else "no suffix"
        raise UsageError(f"{option} {path}: {found}; name it ending in {suffixes} "
                         f"({', '.join(formats.values())})")


def _assignment(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or "." not in key or not value:
        raise argparse.ArgumentTypeError(f"--set {text!r}: expected component.parameter=value")
    return key.strip(), value.strip()


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: allowed range > 0, finite")
    return value


def _add_set(parser, help="override a parameter (repeatable)", metavar="COMPONENT.PARAM=VALUE") -> None:
    parser.add_argument("--set", dest="assignments", action="append", type=_assignment, default=[],
                        metavar=metavar, help=help)


def _add_parameters(parser) -> None:
    parser.add_argument("--parameters", type=Path, metavar="FILE.ssv",
                        help="a parameter set of component.variable values (what tune --output writes), applied "
                             "after the scenario and before --set")


def _add_sensor(parser) -> None:
    from .studies.sensors import SENSOR_CONDITIONS

    parser.add_argument("--sensor", metavar="NAME",
                        help=f"a named sensor condition ({', '.join(SENSOR_CONDITIONS)}): its sensor.* values, and "
                             "the controller's sensor_noise and measurement_delay where it has them; --set wins")


def _overrides(args, ssp=None, sensor: bool = True) -> dict:
    """``--sensor``'s values (for package ``ssp``; not with ``sensor=False``), then ``--parameters``, then
    ``--set``: the later wins.

    A bad parameter file, an unknown sensor condition or a package without a sensor is a usage error.
    """
    from .cli_checks import sensor_values
    from .cosim.ssp import SspError, read_parameter_file

    values = {}
    if sensor and getattr(args, "sensor", None) is not None:
        values = sensor_values(ssp if ssp is not None else args.ssp, args.sensor)
    if getattr(args, "parameters", None) is not None:
        try:
            values.update(read_parameter_file(args.parameters))
        except SspError as error:
            raise UsageError(f"--parameters {error}") from None
    return {**values, **dict(args.assignments)}


def _check_run_grid(ssp, step, stop, output_interval=None, also=()) -> None:
    """The step and stop of a run of ``ssp`` (the SSD's where not given) checked before it opens: a UsageError."""
    from .cosim.ssp import SspError, read_ssp

    try:
        system = read_ssp(ssp)
    except (SspError, OSError, ValueError):
        return  # the run's own opening reports a bad package
    t0 = system.start_time or 0.0
    h = step if step is not None else (system.step_size or 1e-4)
    t_end = stop if stop is not None else (system.stop_time or 10.0)
    check_grid(h, t0, t_end, "--step" if step is not None else "the SSD's step", also)
    if output_interval is not None:
        check_output_interval(h, round((t_end - t0) / h), output_interval)


def _add_workers(parser) -> None:
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="worker processes for the independent runs (default: one per core)")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ehsfmu")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _check_step_stop(args) -> None:
    """A step longer than the run: one line (usage) before anything opens."""
    stop = getattr(args, "stop", None)
    for h in [getattr(args, "step", None), *(getattr(args, "steps", None) or [])]:
        if h is not None and stop is not None and h > stop:
            raise UsageError(f"--step {h:g} exceeds --stop {stop:g}: the run would have no step")


def _refuse_connected(ssp, names, option: str = "--set") -> None:
    """An input driven by a connection takes the connection's value at every step: setting it does nothing."""
    from .cosim.ssp import SspError, read_ssp

    try:
        connections = read_ssp(ssp).connections
    except (SspError, OSError, ValueError):
        return  # the run's own opening reports a bad package
    driven = {f"{c.end_element}.{c.end_connector}": f"{c.start_element}.{c.start_connector}" for c in connections}
    for name in names:
        if name in driven:
            raise UsageError(f"{option} {name}: an input driven by the connection from {driven[name]}; "
                             "its value comes from that output at every step")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ehsfmu", description="Force control of an electrohydraulic actuator as FMI "
                                                "co-simulation FMUs: build, simulate, compare, sweep, tune, "
                                                "figures, robustness, convergence, app.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_run_commands(commands)
    _add_study_commands(commands)
    return parser


def _add_run_commands(commands) -> None:
    """build, simulate, compare."""
    build = commands.add_parser("build", help="build the FMUs into fmus/ and the SSP packages into ssp/")
    build.add_argument("--root", type=Path, default=Path("."), help="project folder (default: current)")
    build.add_argument("--without-status-layer", action="store_true",
                       help="keep pythonfmu's binary as the FMUs' binary (errors then only in the log)")

    simulate = commands.add_parser("simulate", help="co-simulate an SSP package")
    simulate.add_argument("ssp", type=Path, help="the .ssp package")
    simulate.add_argument("--scenario", help="scenario of the package (resources/<scenario>/*.ssv) to apply")
    _add_sensor(simulate)
    _add_parameters(simulate)
    _add_set(simulate)
    simulate.add_argument("--step", type=_positive, help="communication step [s] (default: the SSD's)")
    simulate.add_argument("--stop", type=_positive, help="stop time [s] (default: the SSD's)")
    simulate.add_argument("--engine", choices=("master", "libcosim"), default="master",
                          help="the project's master on fmpy (default) or libcosim (needs libcosimpy)")
    simulate.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default=None,
                          help="master only: gauss-seidel (default) or jacobi; libcosim's is jacobi")
    simulate.add_argument("--output", type=Path, help="file for every connector, written as the run goes "
                                                      "(CSV, or Parquet for .parquet with pyarrow)")
    simulate.add_argument("--output-interval", type=_positive, metavar="DT",
                          help="record every DT seconds, a whole multiple of the step (default: every step); "
                               "the printed metrics use every step")
    simulate.add_argument("--plot", type=Path, help="PNG (or .pdf, .svg) file with force, error and voltage")
    simulate.add_argument("--window", type=_positive, default=2.0,
                          help="start of the steady window of the printed metrics [s] (default 2)")

    compare = commands.add_parser("compare", help="co-simulate several SSP packages on one scenario, "
                                                  "print their metrics side by side")
    compare.add_argument("ssps", nargs="+", metavar="SSP[@component.param=value,...]",
                         help="the .ssp packages, each optionally with overrides of its own row")
    compare.add_argument("--scenario", help="scenario (resources/<scenario>/*.ssv) applied to every package")
    _add_sensor(compare)
    _add_parameters(compare)
    _add_set(compare, help="override a parameter in every package (repeatable)")
    compare.add_argument("--step", type=_positive, help="communication step [s] (default: each SSD's)")
    compare.add_argument("--stop", type=_positive, help="stop time [s] (default: each SSD's)")
    compare.add_argument("--window", type=_positive, default=2.0, help="start of the steady window [s] (default 2)")
    compare.add_argument("--output", type=Path, help="write the table too (.csv, else markdown)")


def _add_study_commands(commands) -> None:
    """sweep, figures, robustness, convergence, app."""
    sweep = commands.add_parser("sweep", help="a parameter grid and/or Monte-Carlo study on worker processes")
    sweep.add_argument("ssp", type=Path, help="the .ssp package")
    sweep.add_argument("--scenario", help="scenario of the package to apply")
    _add_sensor(sweep)
    sweep.add_argument("--grid", action="append", default=[], metavar="COMPONENT.PARAM=V1,V2,...",
                       help="values of one parameter (repeatable: the grid is their product)")
    sweep.add_argument("--monte-carlo", type=int, default=0, metavar="N", help="perturbed samples per grid point")
    sweep.add_argument("--perturb", action="append", default=[], metavar="COMPONENT.PARAM=P%",
                       help="uniform relative perturbation of a parameter around its nominal value (repeatable)")
    sweep.add_argument("--seed", type=int, default=0, help="seed of the Monte-Carlo draws (default 0)")
    _add_parameters(sweep)
    _add_set(sweep, help="a parameter held fixed in every run (repeatable)", metavar="COMPONENT.PARAM=V")
    where = sweep.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local worker processes")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler, e.g. tcp://host:8786")
    sweep.add_argument("--step", type=_positive, help="communication step [s] (default: the SSD's)")
    sweep.add_argument("--stop", type=_positive, help="stop time [s] (default: the SSD's)")
    sweep.add_argument("--window", type=_positive, default=2.0,
                       help="start of the steady window of each run's metrics [s] (default 2)")
    sweep.add_argument("--output", type=Path, required=True, help="results table (.csv, or .parquet with pyarrow)")
    sweep.add_argument("--plot", type=Path, help="PNG: heat map of a 2-D grid, or histograms of a Monte-Carlo study")

    _add_tune_command(commands)

    figures = commands.add_parser("figures", help="write the paper's figures, the metrics table, the rate study "
                                  "(rate.png, rate.md) and the sensor study (sensor.png, sensor.md)")
    figures.add_argument("--edition", choices=tuple(EDITION_FOLDERS), default="native",
                         help="the FMUs to run: native FMI 2.0 (default, fastest), pythonfmu, or fmi3")
    figures.add_argument("--ssp", type=Path, help="the HOSMC package, its siblings beside it "
                                                  "(default: EHSForceControl.ssp of the edition's folder)")
    _add_workers(figures)
    figures.add_argument("--outdir", type=Path, default=Path("figures"))
    figures.add_argument("--step", type=_positive, default=1e-4, help="communication step [s]")
    figures.add_argument("--stop", type=_positive, default=10.0, help="stop time [s]")
    from .studies.robustness import build_parser as robustness_options

    robustness_options(commands.add_parser(
        "robustness", help="Monte-Carlo of the plant's parameters, the higher-fidelity plant and the nominal "
                           "targets for HOSMC, its disturbance-rejecting variants, PI and PIOBC"))
    convergence = commands.add_parser("convergence", help="tracking error against the communication step")
    convergence.add_argument("ssp", type=Path, help="the .ssp package")
    convergence.add_argument("--scenario", help="scenario of the package (resources/<scenario>/*.ssv) to apply")
    _add_sensor(convergence)
    _add_set(convergence)
    convergence.add_argument("--steps", type=_positive_list, default=None,
                             help="communication steps [s], comma-separated (default: 1e-3 ... 2.5e-5)")
    convergence.add_argument("--gammas", type=_positive_list, default=None,
                             help="values of controller.Gamma [1/s] to compare, comma-separated")
    convergence.add_argument("--stop", type=_positive, default=5.0, help="stop time [s] (default 5)")
    _add_workers(convergence)
    convergence.add_argument("--outdir", type=Path, default=Path("figures"))
    app = commands.add_parser("app", help="serve the tuning page in the browser (needs the [app] extra)")
    app.add_argument("ssps", nargs="*", type=Path, metavar="SSP",
                     help="packages to serve (default: ssp/native/*.ssp)")
    app.add_argument("--host", default="127.0.0.1",
                     help="address to bind (default 127.0.0.1: this machine only, no token); any other address "
                          "requires a token")
    app.add_argument("--port", type=int, default=8050, help="port (default 8050)")
    app.add_argument("--token", help="the secret the page requires (at least 16 characters; default: "
                                     "$EHSFMU_APP_TOKEN, else generated beyond loopback and printed in the URL)")


def _add_tune_command(commands) -> None:
    from .studies.tuning import DEFAULT_DRAWS, DEFAULT_HOLDOUT, DEFAULT_TRIALS

    tune = commands.add_parser("tune", help="tune parameters for the worst max |e| over a set of cases, without "
                                            "chattering, failing or exceeding the valve's input range")
    tune.add_argument("ssp", type=Path, help="the .ssp package")
    tune.add_argument("--param", dest="bounds", action="append", default=[], metavar="COMPONENT.NAME=LOW:HIGH",
                      help="a Real parameter to tune and its range (repeatable; log scale if LOW > 0 and "
                           "HIGH/LOW >= 100)")
    tune.add_argument("--step", dest="steps", action="append", type=_positive, default=[], metavar="H",
                      help="communication step [s]; repeatable, every case runs at each (default: the SSD's)")
    _add_set(tune, help="a parameter held fixed in every case (repeatable)", metavar="COMPONENT.PARAM=V")
    _add_sensor(tune)
    tune.add_argument("--draws", type=int, default=DEFAULT_DRAWS,
                      help=f"perturbed plants, the draws of ehsfmu robustness (default {DEFAULT_DRAWS})")
    tune.add_argument("--holdout", type=int, default=DEFAULT_HOLDOUT,
                      help=f"perturbed plants never tuned on, the robustness draws after --draws, checked for the "
                           f"best points (default {DEFAULT_HOLDOUT}; 0: none)")
    tune.add_argument("--seed", type=int, default=0, help="seed of the draws and of the optimizer (default 0)")
    tune.add_argument("--trials", type=int, default=DEFAULT_TRIALS,
                      help=f"at most this many points evaluated (default {DEFAULT_TRIALS})")
    where = tune.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                       help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a dask.distributed scheduler, e.g. tcp://host:8786")
    tune.add_argument("--output", type=Path, metavar="TUNED.ssv", help="write the best set as an SSP parameter set")
    tune.add_argument("--stop", type=_positive, help="stop time [s] (default: the SSD's)")
    tune.add_argument("--window", type=_positive, default=2.0, help="start of the steady window [s] (default 2)")
    realistic = tune.add_mutually_exclusive_group()
    realistic.add_argument("--hf", type=Path, metavar="SSP",
                           help="the realistic-actuator package (default: EHSForceControlHF<suffix>.ssp beside SSP)")
    realistic.add_argument("--no-hf", action="store_true", help="no realistic-actuator cases")


def _tune_plan(args):
    """The cases and the ranges of ``tune``, checked before any run: a UsageError (exit 2) otherwise."""
    from .cosim.master import ParameterError
    from .cosim.ssp import SspError
    from .studies.comparison import check_package
    from .studies.tuning import TuningError, default_cases, holdout_cases, parse_bound

    if args.output is not None and (args.output.is_dir() or args.output.suffix.lower() != ".ssv"):
        raise UsageError(f"--output {args.output}: name a file ending in .ssv (an SSP parameter set)")
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: allowed range >= 1")
    try:
        bounds = [parse_bound(text) for text in args.bounds]
        if not bounds:
            raise TuningError("nothing to tune: give at least one --param COMPONENT.NAME=LOW:HIGH")
        if not check_package(args.ssp).is_file():
            raise SspError(f"{args.ssp}: no such SSP file")
        _refuse_connected(args.ssp, [name for name, _ in args.assignments])
        hf = False if args.no_hf else (args.hf if args.hf is not None else True)
        if args.sensor is not None:
            from .cli_checks import sensor_values

            sensor_values(args.ssp, args.sensor)  # an unknown name or a package without a sensor: one line
        cases = default_cases(args.ssp, args.draws, args.seed, hf, sensor=args.sensor)
        args.holdout_cases = holdout_cases(args.ssp, args.holdout, args.seed, after=max(args.draws, 0),
                                           sensor=args.sensor) if args.holdout else None
    except (TuningError, ParameterError) as error:
        raise UsageError(str(error)) from None
    packages = list(dict.fromkeys(case.ssp for case in cases))
    for step in args.steps or [None]:
        for package in packages:
            _check_run_grid(package, step, args.stop)
    check_tuning_ranges(packages, bounds)
    args.fixed = _overrides(args, sensor=False)  # the cases carry the sensor, each its own noise seed
    return cases, bounds


def _tune(args) -> int:
    from .cosim.master import ParameterError
    from .studies.pool import release_prepared
    from .app.tuner import edges
    from .studies.tuning import TuningError, results_table, tune, write_parameter_set

    cases, bounds = _tune_plan(args)
    try:
        result = tune(cases, bounds, args.steps or (None,), args.fixed, args.seed, args.trials, args.stop,
                      args.window, args.workers, args.scheduler, progress_stream=sys.stderr,
                      holdout=args.holdout_cases)
    except (TuningError, ParameterError) as error:
        raise UsageError(str(error)) from None
    finally:
        release_prepared()
    print(f"{args.ssp.name}: {len(cases)} cases, {result.trials} trials (differential evolution, seed {args.seed})")
    print(results_table(result.evaluation, args.window), end="")
    if getattr(result, "holdout", None) is not None:
        print(f"\nthe hold-out (never tuned on), at the reported point:\n" + results_table(result.holdout, args.window),
              end="")
    if not result.feasible:
        print(f"ehsfmu tune: {result.infeasible_message()}", file=sys.stderr)
        return 1
    for edge in edges(result.bounds, result.best):
        print(f"ehsfmu tune: warning: {edge}", file=sys.stderr)
    if args.output is not None:
        print(write_parameter_set(args.output, result))
    print(result.line())
    return 0


def _app(args) -> int:
    from .cosim.ssp import SspError

    packages = args.ssps or sorted(EDITION_FOLDERS["native"].glob("*.ssp"))
    if not packages:
        raise SspError(f"no package in {EDITION_FOLDERS['native']} (build them with: python build_fmu.py)")
    from .studies.comparison import check_package

    for path in packages:
        check_package(path)
    missing = [str(p) for p in packages if not p.is_file()]
    if missing:
        raise SspError(f"no such SSP file: {', '.join(missing)}")
    if not 0 < args.port < 65536:
        raise UsageError(f"--port {args.port}: allowed range 1 ... 65535")
    try:
        from .app.access import page_token
        from .app.page import serve
    except ImportError as error:
        raise ImportError(f"the tuning page needs the [app] extra (pip install -e '.[app]'): {error}") from None
    try:
        token = page_token(args.host, args.token)
    except ValueError as error:
        raise UsageError(str(error)) from None
    serve(packages, host=args.host, port=args.port, token=token, log=lambda m: print(m, flush=True))
    return 0


def _positive_list(text: str) -> list[float]:
    return [_positive(part) for part in text.split(",") if part.strip()]


def _convergence(args) -> int:
    from .cosim.ssp import read_ssp
    from .studies.comparison import check_package
    from .studies.convergence import DEFAULT_STEPS, convergence_study, convergence_table, plot_convergence
    from .studies.convergence import WINDOW as CONVERGENCE_WINDOW

    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: allowed range >= 1")
    check_package(args.ssp)
    _refuse_connected(args.ssp, [name for name, _ in args.assignments])
    if args.stop <= CONVERGENCE_WINDOW:
        raise UsageError(f"--stop {args.stop:g}: the errors are measured after {CONVERGENCE_WINDOW:g} s; give a "
                         f"stop after it (default 5)")
    check_scenario(args.ssp, args.scenario)
    steps = args.steps or DEFAULT_STEPS
    for step in steps:
        _check_run_grid(args.ssp, step, args.stop)
    overrides = _overrides(args)
    if args.ssp.is_file():
        check_known_parameters(args.ssp, overrides)
    # without --scenario the SSD's own bindings apply: name the scenario they bind (fig3 in the project's packages)
    name = args.scenario or read_ssp(args.ssp).scenario or "default"
    rows = convergence_study(args.ssp, args.scenario, steps=steps, stop=args.stop,
                             gammas=args.gammas or (None,), overrides=overrides,
                             log=lambda m: print(m, file=sys.stderr), workers=args.workers)
    args.outdir.mkdir(parents=True, exist_ok=True)
    table = convergence_table(rows)
    (args.outdir / f"convergence_{name}.md").write_text(
        f"Convergence of {args.ssp.name}, scenario {name}, {args.stop:g} s, Gauss-Seidel.\n\n" + table)
    plot_convergence(rows, args.outdir / f"convergence_{name}.png",
                     f"{args.ssp.name}, scenario {name}: max |e| after 2 s")
    print(table, end="")
    print(args.outdir / f"convergence_{name}.md")
    print(args.outdir / f"convergence_{name}.png")
    return 0


#: The input range of a real servo valve [V], drawn beside an unlimited controller's output.
VALVE_RANGE = 10.0


def _output_limit(ssp, scenario, overrides) -> float | None:
    """The controller's output limit ±Vmax [V] of the run, or None where its output is not limited."""
    from .cosim.master import ParameterError
    from .studies.pool import prepared

    try:
        system = prepared(ssp, scenario)
        values = {tunable.key: tunable.value for tunable in system.tunables}
        values.update(system.check(overrides))
    except (ParameterError, ValueError, OSError):
        return None
    if values.get("controller.saturate_output") and values.get("controller.Vmax") is not None:
        return float(values["controller.Vmax"])
    return None


def _plot(result, path: Path, window: float = 2.0, limit: float | None = None) -> None:
    """Force, error, the error after the steady window (its own scale: the start does not hide it) and Vin.

    The Vin panel draws the controller's output limit ±``limit``, or says the output is not limited.
    """
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = result.dtype.names
    time = result["time"]
    steady = time >= window - 1e-12
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    if "reference.F_ref" in names:
        axes[0].plot(time, result["reference.F_ref"], "k--", lw=1, label="reference.F_ref")
    if "plant.F" in names:
        axes[0].plot(time, result["plant.F"], label="plant.F")
    axes[0].set_ylabel("force [N]")
    axes[0].legend(loc="lower right")
    if "reference.F_ref" in names and "plant.F" in names:
        error = result["reference.F_ref"] - result["plant.F"]
        axes[1].plot(time, error)
        if np.count_nonzero(steady) > 1:
            axes[2].plot(time[steady], error[steady], color="C1")
            axes[2].set_xlim(time[0], time[-1])
        else:
            axes[2].text(0.5, 0.5, f"the run ends before {window:g} s", transform=axes[2].transAxes, ha="center")
    axes[1].set_ylabel("error [N]")
    axes[2].set_ylabel(f"error after {window:g} s [N]")
    if "controller.Vin" in names:
        axes[3].plot(time, result["controller.Vin"])
        for level in (-(limit or VALVE_RANGE), limit or VALVE_RANGE):
            axes[3].axhline(level, color="k", ls=":", lw=1)
        axes[3].set_title(f"controller output limited to ±{limit:g} V (dotted)" if limit is not None else
                          f"controller output not limited (saturate_output false); dotted: a real valve's "
                          f"±{VALVE_RANGE:g} V", fontsize=9)
    axes[3].set(ylabel="Vin [V]", xlabel="t [s]")
    # fixed margins (room for six-digit tick labels): tight_layout would draw the figure once more
    fig.subplots_adjust(left=0.11, right=0.98, bottom=0.05, top=0.98, hspace=0.16)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, pil_kwargs={"compress_level": 1})  # fast zlib: the PNG is ~10 % larger
    plt.close(fig)


def _check_simulate_arguments(args) -> None:
    """Everything about ``simulate``'s arguments that can be known before a package is opened."""
    from .studies.comparison import check_package

    check_package(args.ssp)
    _refuse_connected(args.ssp, [name for name, _ in args.assignments])
    if args.engine == "libcosim" and args.algorithm == "gauss-seidel":
        raise ValueError("--algorithm gauss-seidel: libcosim's fixed-step algorithm is jacobi")
    if args.engine == "libcosim" and args.output_interval is not None:
        raise ValueError("--output-interval: the libcosim engine records every step")
    check_scenario(args.ssp, args.scenario)
    _check_run_grid(args.ssp, args.step, args.stop, args.output_interval)
    _check_file_name("--output", args.output, OUTPUT_SUFFIXES)
    _check_file_name("--plot", args.plot, PLOT_SUFFIXES)
    if args.output is not None and args.output.suffix.lower() == ".parquet":
        from .cosim.results import file_sink  # refuses a Parquet name without pyarrow, and opens nothing

        if args.engine == "libcosim":
            raise UsageError(f"--output {args.output}: the libcosim engine writes CSV only")
        file_sink(args.output)
    args.overrides = _overrides(args)
    if args.ssp.is_file():
        check_known_parameters(args.ssp, args.overrides)


def _steady_samples(grid, window: float) -> int:
    """How many communication points of ``grid`` are in the steady window (t_k >= window)."""
    first = max(0, math.ceil((window - 1e-12 - grid.t0) / grid.h))
    return max(0, grid.n + 1 - first)


def _simulate(args) -> int:
    _check_simulate_arguments(args)
    if args.engine == "libcosim":
        return _simulate_libcosim(args)
    from .cosim.master import CoSimulation, CoSimulationError
    from .cosim.results import ArraySink, Decimated, file_sink
    from .studies.metrics import MetricsSink
    from .studies.progress import progress_bar

    args.algorithm = args.algorithm or "gauss-seidel"
    with CoSimulation(args.ssp, args.scenario, args.overrides) as cosim:
        grid = cosim.grid(args.step, args.stop, output_interval=args.output_interval)
        metrics = MetricsSink(window=args.window)
        sinks = [metrics] if metrics.applies(cosim.columns) else []
        # the reading's error beside the true force's: the same sums with F_meas in place of the reference
        reading = MetricsSink(reference="sensor.F_meas", window=args.window)
        sinks += [reading] if sinks and reading.applies(cosim.columns) else []
        writer = Decimated(file_sink(args.output), grid.every) if args.output is not None else None
        plot = Decimated(ArraySink(), max(grid.every, grid.n // 20000)) if args.plot is not None else None
        sinks += [s for s in (writer, plot) if s is not None]
        label = f"{args.ssp.name} {cosim.system.scenario}"
        done = [0]

        def advance(rows):
            bar.update(rows - done[0])
            done[0] = rows

        with progress_bar(grid.n + 1, label) as bar:
            try:
                cosim.execute(grid, args.algorithm, sinks, progress=advance)
            except CoSimulationError as error:
                if writer is None:
                    raise
                raise CoSimulationError(f"{error}; the {writer.rows} rows before it are in {args.output}",
                                        error.component, error.time) from None
            except KeyboardInterrupt:
                kept = f": the {writer.rows} rows before it are in {args.output}" if writer is not None else ""
                print(f"ehsfmu simulate: interrupted at t = {grid.t0 + max(done[0] - 1, 0) * grid.h:g} s{kept}", file=sys.stderr)
                return 130
        scenario = cosim.system.scenario
    if plot is not None:
        _plot(plot.result, args.plot, args.window, _output_limit(args.ssp, args.scenario, args.overrides))
    print(f"{args.ssp.name}: scenario {scenario}, {grid.n} steps of {grid.h:g} s, {args.algorithm}"
          + (f", {writer.rows} rows in {args.output}" if writer is not None else ""))
    if sinks and sinks[0] is metrics:
        samples = _steady_samples(grid, args.window)
        _print_metrics(lambda: metrics.metrics, args.window, grid.t0 + grid.n * grid.h, samples)
        if reading in sinks and samples >= 2 and reading.metrics.max_error > 0:
            print(f"the sensor's reading: max |F_meas - F| after {args.window:g} s = {reading.metrics.max_error:.4g} N, "
                  f"RMS {reading.metrics.rms_error:.4g} N (the metrics above are of the true force plant.F)")
    return 0


def _print_metrics(metrics, window: float, end: float, samples: int) -> None:
    """The steady-state metrics with their window, or one line saying why there are none.

    ``metrics`` is called only when the window holds two samples or more: one sample would
    give max = RMS and no total variation, which describe nothing.
    """
    if samples < 2:
        print(f"no steady-state metrics: the run ends at {end:g} s and the steady window starts at {window:g} s "
              f"({samples} sample{'' if samples == 1 else 's'}); run past it (--stop) or move it (--window T0)")
        return
    m = metrics()
    print(f"max |e| after {window:g} s = {m.max_error:.4g} N, RMS e = {m.rms_error:.4g} N, "
          f"peak |Vin| = {m.peak_vin:.4g} V, TV(Vin) after {window:g} s = {m.total_variation_vin:.4g} V "
          f"(window {window:g} to {end:g} s, {samples} samples)")


def _simulate_libcosim(args) -> int:
    import numpy as np

    from .cosim.libcosim_engine import simulate_ssp_libcosim
    from .cosim.master import CoSimulationError, write_csv
    from .studies.metrics import tracking_metrics

    try:
        result = simulate_ssp_libcosim(args.ssp, args.scenario, args.overrides, step=args.step,
                                       stop=args.stop)
    except CoSimulationError as error:
        if args.output is not None and error.result is not None:
            write_csv(error.result, args.output)
        raise
    if args.output is not None:
        write_csv(result, args.output)
    if args.plot is not None:
        _plot(result, args.plot, args.window, _output_limit(args.ssp, args.scenario, args.overrides))
    names = result.dtype.names
    from .cosim.ssp import read_ssp

    scenario = args.scenario or read_ssp(args.ssp).scenario  # libcosim applies the SSD's bindings
    print(f"{args.ssp.name}: scenario {scenario}, {len(result) - 1} steps of "
          f"{result['time'][1] - result['time'][0]:g} s, jacobi (libcosim)")
    if {"reference.F_ref", "plant.F", "controller.Vin"} <= set(names):
        rows = slice(1, None)  # libcosim's first row is before initialization
        time = result["time"][rows]
        _print_metrics(lambda: tracking_metrics(time, result["reference.F_ref"][rows], result["plant.F"][rows],
                                                result["controller.Vin"][rows], window=args.window),
                       args.window, float(time[-1]), int(np.count_nonzero(time >= args.window - 1e-12)))
    return 0


def _compare(args) -> int:
    from .studies.comparison import compare_systems, comparison_markdown, parse_system, write_comparison

    systems = [parse_system(text) for text in args.ssps]
    if args.stop is not None and args.stop <= args.window:
        raise UsageError(f"--stop {args.stop:g} must be after the window start {args.window:g} s")
    if args.output is not None and args.output.is_dir():
        raise UsageError(f"--output {args.output}: is a folder; name a file (.csv, else markdown)")
    common = {}
    for text, (path, own) in zip(args.ssps, systems):
        if path.is_file():  # a missing package is its row's error
            _refuse_connected(path, [name for name, _ in args.assignments])
            _refuse_connected(path, list(own), text.partition("@")[0] + "@")
            check_scenario(path, args.scenario)
            _check_run_grid(path, args.step, args.stop)
            common[path] = _overrides(args, path)  # a parameter a package lacks is its row's error
    # a package that is missing or broken is a row with its error, as an FMU failing is
    rows = compare_systems(systems, args.scenario, step=args.step, stop=args.stop,
                           window=args.window, log=lambda m: print(m, file=sys.stderr),
                           overrides_of=lambda path: common.get(path, _overrides(args, path)))
    scenario = args.scenario or "of each package's SSD (its parameter bindings)"
    print(f"scenario {scenario}" + (f", h = {args.step:g} s" if args.step else ""))
    print(comparison_markdown(rows, args.window), end="")
    if args.output is not None:
        write_comparison(rows, args.output, args.window)
        print(args.output)
    failed = [row for row in rows if row.metrics is None]
    if failed:
        print(f"ehsfmu compare: {len(failed)} of {len(rows)} systems failed: "
              f"{', '.join(row.ssp for row in failed)} (their rows give the reason)", file=sys.stderr)
    return 1 if failed else 0


def _refuse_repeated(grid, perturbed, fixed) -> None:
    """A parameter given twice in one sweep (two --grid, --grid and --set, --perturb and either): one would lose."""
    seen = {}
    for option, names in (("--set", list(fixed)), ("--grid", [n for n, _ in grid]),
                          ("--perturb", [n for n, _ in perturbed])):
        for name in names:
            if name in seen:
                raise UsageError(f"{name}: given by {seen[name]} and again by {option}; give each parameter once")
            seen[name] = option


def _sweep(args) -> int:
    from .cosim.master import ParameterError
    from .cosim.ssp import SspError
    from .studies.pool import release_prepared
    from .studies.sweep import build_study, parse_grid, parse_perturbation, plot_study, run_study, write_rows

    if not args.ssp.is_file():
        raise SspError(f"{args.ssp}: no such SSP file")
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: allowed range >= 1")
    if args.monte_carlo < 0:
        raise ValueError(f"--monte-carlo {args.monte_carlo}: allowed range >= 0")
    if args.stop is not None and args.stop <= args.window:
        raise UsageError(f"--stop {args.stop:g} must be after the window start {args.window:g} s "
                         "(move it with --window T0)")
    try:  # every name and value checked against the package before any run: a usage error
        grid = [parse_grid(text) for text in args.grid]
        perturbed = [parse_perturbation(text) for text in args.perturb]
        _refuse_repeated(grid, perturbed, dict(args.assignments))
        _refuse_connected(args.ssp, list(dict(args.assignments)))
        _refuse_connected(args.ssp, [n for n, _ in grid], "--grid")
        check_scenario(args.ssp, args.scenario)
        _check_run_grid(args.ssp, args.step, args.stop)
        varied = {n for n, _ in grid} | {n for n, _ in perturbed}  # a --grid of a sensor value beats --sensor
        fixed = {name: value for name, value in _overrides(args).items() if name not in varied}
        study = build_study(args.ssp, args.scenario, grid, args.monte_carlo,
                            perturbed, args.seed, args.step, args.stop, fixed=fixed, window=args.window)
    except (ParameterError, ValueError) as error:
        print(f"ehsfmu sweep: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    finished = []
    try:
        rows = run_study(study, workers=args.workers, scheduler=args.scheduler, on_row=finished.append,
                         progress_stream=sys.stderr)
    except KeyboardInterrupt:
        rows = sorted(finished, key=lambda r: r["run"])
        write_rows(rows, args.output)
        print(f"\nehsfmu sweep: interrupted: {len(rows)} of {len(study.runs)} runs finished, written to "
              f"{args.output}", file=sys.stderr)
        return 130
    finally:
        release_prepared()
    write_rows(rows, args.output)
    failed = sum(r["status"] != "ok" for r in rows)
    print(f"{len(rows)} run{'' if len(rows) == 1 else 's'}, {failed} failed: {args.output}")
    if args.plot is not None:
        plot_study(rows, study, args.plot, [name for name, _ in grid], args.monte_carlo)
        print(args.plot)
    if rows and failed == len(rows):
        first = next(r["error"] for r in rows if r["status"] != "ok")
        print(f"ehsfmu sweep: error: every run failed; the first: {first}", file=sys.stderr)
        return 1
    return 0


def _figures(args) -> int:
    from .studies.figures import write_figures
    from .cosim.ssp import SspError

    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: allowed range >= 1")
    ssp = args.ssp or EDITION_FOLDERS[args.edition] / DEFAULT_SSP.name
    if ssp.is_dir():
        from .studies.comparison import check_package

        check_package(ssp)
    if not ssp.is_file():
        raise SspError(f"{ssp}: no such SSP package (build it with: python build_fmu.py)")
    _check_figures_grid(args.step, args.stop)
    failures = []
    try:
        for path in write_figures(args.outdir, ssp, step=args.step, stop=args.stop, workers=args.workers,
                                  log=lambda m: print(m, file=sys.stderr), failures=failures):
            print(path)
    except RuntimeError as error:  # a run that failed other than by an FMU failure: no figure drawn
        raise _FiguresFailed(" ".join(str(error).split())) from None
    if failures:
        name, cause = failures[0]
        names = ", ".join(n for n, _ in failures)
        raise _FiguresFailed(f"{len(failures)} not written ({names}); the others are in {args.outdir}; "
                             f"{name}: {' '.join(cause.split())}")
    return 0


def _check_figures_grid(step: float, stop: float) -> None:
    """The figures' runs (``stop``, their first second) and the rate study's (its steps, ``stop``; the sensor
    study's 1 ms is one of them) can be made."""
    from .studies.figures import METRICS_WINDOW
    from .studies.rate import STEPS as RATE_STEPS

    if stop <= METRICS_WINDOW:
        raise UsageError(f"--stop {stop:g}: the metrics and the error panels after {METRICS_WINDOW:g} s need a stop "
                         f"after it, e.g. --stop {2 * METRICS_WINDOW:g} (default 10)")
    check_grid(step, 0.0, stop, "--step", also=(1.0,))
    for rate_step in RATE_STEPS:
        if abs(round(stop / rate_step) * rate_step - stop) > 1e-9 * stop:
            whole = round(stop / max(RATE_STEPS)) * max(RATE_STEPS)
            raise UsageError(f"--stop {stop:g}: the rate study's step {rate_step:g} s does not divide it; give a "
                             f"whole multiple of {max(RATE_STEPS):g} s, e.g. --stop {whole:g}")


class _FiguresFailed(Exception):
    """A figure's run failed: one line, exit status 1."""


def _robustness(args) -> int:
    from .studies.robustness import run

    if args.draws < 1:
        raise UsageError(f"--draws {args.draws}: allowed range >= 1")
    if not 0 < args.perturb < 100:
        raise UsageError(f"--perturb {args.perturb:g}: allowed range 0 < P < 100 (a half-width in %)")
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: allowed range >= 1")
    check_grid(args.step, 0.0, args.stop if args.stop is not None else 10.0, "--step")
    if args.sensor is not None:
        from .studies.baselines import tuned_pi
        from .studies.sensors import sensor_condition
        try:
            sensor_condition(args.sensor)
            tuned_pi(args.step, args.sensor)
        except ValueError as error:
            raise UsageError(f"--sensor {args.sensor}: {error}") from None

    print(run(args), end="")
    print(args.output / "robustness.md")
    return 0


def _build(args) -> int:
    from .build import build_all

    root = args.root.resolve()
    if not (root / "fmus" / "EHSPlant.py").is_file():
        raise FileNotFoundError(f"{root}: not the project folder (no fmus/EHSPlant.py)")
    for path in build_all(root, status_layer=not args.without_status_layer):
        print(path)
    return 0


def _show_fmu_warnings_as_lines(command: str) -> None:
    """An FMU's warning (:class:`~ehsfmu.cosim.master.FmuWarning`) as one line on stderr, once per message."""
    import warnings

    from .cosim.master import FmuWarning

    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, FmuWarning):
            print(f"ehsfmu {command}: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show


def main(argv=None) -> int:
    from .cosim.master import CoSimulationError, ParameterError
    from .cosim.ssp import SspError
    from .cosim.stepper import CompileError
    from .fmi.native_edition import NativeBuildError

    argv = _attach_negative_values(list(sys.argv[1:] if argv is None else argv))
    args = _build_parser().parse_args(argv)
    _show_fmu_warnings_as_lines(args.command)
    try:
        _check_step_stop(args)
        return {"build": _build, "simulate": _simulate, "compare": _compare, "sweep": _sweep, "tune": _tune,
                "figures": _figures, "convergence": _convergence, "robustness": _robustness,
                "app": _app}[args.command](args)
    except UsageError as error:
        print(f"ehsfmu {args.command}: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    except (SspError, ParameterError, CoSimulationError, FileNotFoundError, ValueError, ImportError,
            OSError, CompileError, NativeBuildError, _FiguresFailed) as error:
        message = " ".join(str(error).split())
        print(f"ehsfmu {args.command}: error: {message}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"ehsfmu {args.command}: interrupted", file=sys.stderr)
        return 130


def run() -> None:
    """Console entry point: :func:`main`, then the normal exit without the last garbage collection
    (:func:`ehsfmu.cosim.instances.exit_process`, measurably faster than a plain exit after a run)."""
    from .cosim.instances import exit_process

    exit_process(main())


if __name__ == "__main__":
    run()
