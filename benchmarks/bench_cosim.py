"""Co-simulation throughput of the fig3 loop: the master against the C floors, scipy and libcosim.

Run ``python benchmarks/bench_cosim.py [options]`` from the project folder after ``python build_fmu.py``
(and, for (g), the old tree's FMUs: ``cd BASE && PYTHONPATH=BASE/src python build_fmu.py``).
Every figure is the fig3 scenario (r = 1200 + 200 sin 2t, HOSMC) at h = 1e-4 s, given per
communication step (µs), timed in this one run: the figures are measured in rounds, one sample of
each per round (the machine may be shared and noisy), and reported as the median and the min over the
rounds; the ratios are ratios of medians of the same run (for (g) see below).

(a)  the physical floor: ``benchmarks/fig3_floor.c`` on the C model functions (plant_advance,
     hosmc_advance/hosmc_sample, reference_signal; no disturbance), 10 s; its max |e| after 2 s must
     equal the co-simulation's (checked to all digits);
(a') the FMI floor: the same program running the master's loop over the native FMUs' FMI 2.0
     functions in C (the sum of the raw call costs, with the master's row and connections);
(b)  the master (``ehsfmu.cosim.master``) with the native FMUs (``ssp/native/EHSForceControl.ssp``), 10 s,
     its Python step loop: the loop alone (``CoSimulation.execute`` without sinks, the phase ``_step_loop``
     timed; loading, instantiation and initialization excluded), and the whole ``CoSimulation.run``;
(b') the same with the compiled step loop (``ehsfmu.cosim.stepper``, what the master uses by default for
     such FMUs), phase ``_compiled_step_loop``;
(c)  the master with the pythonfmu FMUs (``ssp/EHSForceControl.ssp``), measured as (b), ``--pythonfmu-stop`` s;
(d)  the monolithic scipy solve of the same closed loop (``ehsfmu.studies.continuous.simulate_closed_loop``,
     DOP853, rtol 1e-8, output every 1e-3 s), 10 s, per 1e-4 s of simulated time;
(e)  libcosim with the native FMUs: ``simulate_ssp_libcosim`` (its Python loop reads every output at every
     step), as the marginal cost per step (10 s run minus a 10-step run, so loading is excluded); and
     (e') libcosim's own C++ loop, ``CosimExecution.simulate_until`` with no observer;
(f)  one native HOSMCController step in C (dlopen of its binary): fmi2SetReal of its 5 inputs +
     fmi2DoStep + fmi2GetReal of its outputs, on the inputs it receives in fig3, over 1e6 steps; and
     fmi2DoStep alone (inputs held); the other FMUs likewise;
(g)  the master's refactor: the old master (``--base``, its own pythonfmu FMUs) against this one (its
     pythonfmu FMUs), and both masters on the same native FMUs, each in a worker process of its own tree,
     in many short interleaved pairs (the order alternating), as the marginal cost per step of ``run``;
     new/old is the ratio of the fastest runs (contention only ever slows a run down), with the median
     of the paired ratios beside it;
(h)  the cost of one FMI call from Python (ctypes, native DisturbanceSource), of a numpy item copy and of
     the row into the block, to account for the time of (b), and what would take it closer to (a').

With ``--extras`` also: fmpy's ``simulate_ssp`` on the native package, the master with trivial
pythonfmu FMUs (the pythonfmu floor), and wall time against 1e4/1e5/1e6 steps with the peak RSS of a
1e6-step run (native FMUs). Then writes the table to ``benchmarks/results.md`` and prints it.

Timing: the process's CPU time by default (``--clock wall`` for wall-clock time), so that the time the
process waits for a core on a shared machine is left out; libcosim's figures then count all its threads.

Options:
  --rounds N          rounds of measurement (default 5; ``--quick``: 2)
  --pairs N           old/new pairs per round and kind of FMU in (g) (default 8; ``--quick``: 2)
  --g-stop S          simulated time of each run in (g) (default 0.5 s; ``--quick``: 0.2 s)
  --clock cpu|wall    the clock of every figure (default cpu)
  --pythonfmu-stop S  simulated time of the pythonfmu runs (c), (g) (default 1 s; ``--quick``: 0.5 s)
  --quick             fewer rounds and shorter pythonfmu runs
  --base DIR          the old tree for (g) (default /work/base); ``--no-base`` skips (g)
  --no-libcosim       skip (e)
  --extras            the extra figures above
  --output PATH       where to write the table (default benchmarks/results.md)
  --json PATH         also write every sample (µs per step, per round) to a JSON file
"""
from __future__ import annotations

import argparse
import ctypes
import datetime
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_native  # noqa: E402
from ehsfmu.cosim.master import CoSimulation  # noqa: E402
from ehsfmu.cosim.ssp import NS, read_ssp  # noqa: E402
from ehsfmu.studies.continuous import simulate_closed_loop  # noqa: E402
from ehsfmu.studies.metrics import tracking_metrics  # noqa: E402
from ehsfmu.studies.scenarios import scenario_parameters  # noqa: E402

SSP = ROOT / "ssp" / "EHSForceControl.ssp"
NATIVE_SSP = ROOT / "ssp" / "native" / "EHSForceControl.ssp"
STEP = 1e-4
STOP = 10.0
STEPS = int(round(STOP / STEP))
SMALL = 10  # steps of the short run subtracted for marginal costs
TARGET_MASTER_US, TARGET_CONTROLLER_US = 5.0, 0.5
#: The clock of every Python-side figure (``--clock``): the process's CPU time by default.
CLOCKS = {"cpu": time.process_time, "wall": time.perf_counter}
clock = CLOCKS["cpu"]

TRIVIAL = '''from pythonfmu import Fmi2Slave, Fmi2Causality, Fmi2Variability, Fmi2Initial, Real


class {name}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for variable in {inputs!r}:
            setattr(self, variable, 0.0)
            self.register_variable(Real(variable, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous))
        for variable in {outputs!r}:
            setattr(self, variable, 0.0)
            self.register_variable(Real(variable, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        return True
'''

# A worker of one tree for (g): reads "SSP STOP" lines, answers the seconds of CoSimulation.run.
WORKER = r'''
import sys, time
clock = {"cpu": time.process_time, "wall": time.perf_counter}[sys.argv[1]]
try:
    from ehsfmu.cosim.master import CoSimulation, exit_process
except ImportError:
    from ehsfmu.master import CoSimulation, exit_process
import ehsfmu
print(ehsfmu.__file__, flush=True)
loaded = {}
for line in sys.stdin:
    ssp, stop = line.split()
    if ssp not in loaded:
        loaded[ssp] = CoSimulation(ssp, "fig3")
        loaded[ssp].run(step=1e-4, stop=1e-3)  # load the FMUs' code once
    start = clock()
    loaded[ssp].run(step=1e-4, stop=float(stop))
    print(clock() - start, flush=True)
for cosim in loaded.values():
    cosim.close()
# each tree's own exit: an older tree's pythonfmu FMUs abort a normal exit, its exit_process skips it
exit_process(0)
'''


class Samples(dict):
    """µs per step by figure, one value per round."""

    def add(self, key, value):
        self.setdefault(key, []).append(value)

    def median(self, key):
        return statistics.median(self[key]) if self.get(key) else None

    def min(self, key):
        """The min over the rounds (of the per-round mins where a sample has its own, ``key.min``)."""
        values = self.get(key + ".min") or self.get(key)
        return min(values) if values else None


# ---- the measurements ---------------------------------------------------------------------------

class MasterTimer:
    """One loaded system (loading excluded from every figure), timed phase by phase."""

    def __init__(self, ssp, scenario="fig3", compiled=True):
        self.cosim = CoSimulation(ssp, scenario)
        self.cosim.compiled = compiled  # the compiled step loop where the FMUs suit it (ehsfmu.cosim.stepper)
        self.cosim.run(step=STEP, stop=SMALL * STEP)  # load the FMUs' code once

    def loop(self, stop) -> tuple[float, float]:
        """(µs per step of the step loop alone, µs per step of the whole execute) without sinks."""
        cosim = self.cosim
        grid = cosim.grid(step=STEP, stop=stop)
        phase = {}

        def timed(original):
            def timed_loop(*args, **kwargs):
                start = clock()
                try:
                    return original(*args, **kwargs)
                finally:
                    phase["loop"] = clock() - start
            return timed_loop

        cosim._step_loop, cosim._compiled_step_loop = timed(cosim._step_loop), timed(cosim._compiled_step_loop)
        try:
            start = clock()
            cosim.execute(grid, "gauss-seidel", [])
            total = clock() - start
        finally:
            del cosim._step_loop, cosim._compiled_step_loop
        return phase["loop"] / grid.n * 1e6, total / grid.n * 1e6

    def run(self, stop):
        """(µs per step of the whole CoSimulation.run, its result)."""
        start = clock()
        result = self.cosim.run(step=STEP, stop=stop)
        return (clock() - start) / int(round(stop / STEP)) * 1e6, result

    def close(self):
        self.cosim.close()


def max_error(result) -> float:
    return tracking_metrics(result["time"], result["reference.F_ref"], result["plant.F"],
                            result["controller.Vin"]).max_error


def scipy_time(stop=STOP) -> float:
    plant, controller, reference, _ = scenario_parameters(SSP, "fig3")
    start = clock()
    simulate_closed_loop(plant, controller, reference, stop_time=stop, output_step=1e-3)
    return (clock() - start) / int(round(stop / STEP)) * 1e6


def libcosim_marginal() -> tuple[float, float]:
    """(marginal µs per step of simulate_ssp_libcosim, max |e| of its run)."""
    from ehsfmu.cosim.libcosim_engine import simulate_ssp_libcosim

    start = clock()
    simulate_ssp_libcosim(NATIVE_SSP, "fig3", stop=SMALL * STEP)
    short = clock() - start
    start = clock()
    result = simulate_ssp_libcosim(NATIVE_SSP, "fig3", stop=STOP)
    full = clock() - start
    return (full - short) / (STEPS - SMALL) * 1e6, max_error(result[1:])


def libcosim_own_loop() -> float:
    """µs per step of libcosim's simulate_until, no observer (fig3 is the package's default scenario)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    if read_ssp(NATIVE_SSP).scenario != "fig3":
        raise RuntimeError("fig3 is not the package's default scenario")
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(NATIVE_SSP), step_size=int(round(STEP * 1e9)))
    start = clock()
    if not execution.simulate_until(int(round(STOP * 1e9))):
        raise RuntimeError("libcosim simulate_until failed")
    return (clock() - start) / STEPS * 1e6


def python_call_costs(n=50_000, repeats=5) -> dict:
    """µs per operation of the master's step loop, from Python (min over interleaved repeats).

    The master's own instances (:mod:`ehsfmu.cosim.instances`, bound as for the step loop) of the native
    DisturbanceSource (``do_step``, ``get_outputs``: 2 outputs, ~20 ns of C work) and EHSPlant at rest
    (``set_inputs``: 3 inputs); for comparison the same doStep through fmpy's raw function with its
    declared ``argtypes``, and through a ``functools.partial`` of the loop's function with pre-built
    arguments and a time object shared by all components (no Python frame per call); then the numpy item
    copy of a connection (``row[target] = row[source]``) and the copy of the row into the block.
    The loop's own cost (iteration, the time argument) is subtracted.
    """
    import functools

    import numpy as np
    from fmpy import read_model_description

    from ehsfmu.cosim.instances import create_instance, extracted

    row, block = np.zeros(32), np.zeros((4096, 32))
    instances = {}
    for name in ("DisturbanceSource", "EHSPlant"):
        path = ROOT / "fmus" / "native" / f"{name}.fmu"
        description = read_model_description(str(path))
        variables = description.modelVariables
        inputs = [v.valueReference for v in variables if v.causality == "input"]
        outputs = [v.valueReference for v in variables if v.causality == "output"]
        instance = create_instance(description, f"bench{name}", description, extracted(path), inputs, outputs,
                                   row, 1, 1 + len(inputs))
        instance.create(0.0, 1e9)
        instance.bind()
        instance.enter_initialization(0.0, 1e9)
        if inputs:
            instance.set_inputs()
        instance.exit_initialization()
        instances[name] = instance
    source, plant = instances["DisturbanceSource"], instances["EHSPlant"]
    fmpy_do_step, component, h = source.fmu._functions["fmi2DoStep"], source.fmu.component, STEP
    shared_time = ctypes.c_double()
    partial_step = functools.partial(source._do_step, ctypes.c_void_p(component), shared_time, ctypes.c_double(h),
                                     ctypes.c_int(1))
    clock_of = {"k": 0}  # the FMU's time: it must move on step by step

    def master_step():
        k = clock_of["k"]
        for i in range(k, k + n):
            source.do_step(i * h, h)
        clock_of["k"] = k + n

    def fmpy_step():
        k = clock_of["k"]
        for i in range(k, k + n):
            fmpy_do_step(component, i * h, h, 1)
        clock_of["k"] = k + n

    def partial_do_step():
        k = clock_of["k"]
        for i in range(k, k + n):
            shared_time.value = i * h
            partial_step()
        clock_of["k"] = k + n

    partial_get = functools.partial(source._get, *source._get_args)

    def partial_get_outputs():
        for _ in range(n):
            partial_get()

    def loop_with_time():
        for i in range(n):
            i * h

    def get_outputs():
        for _ in range(n):
            source.get_outputs()

    def set_inputs():
        for _ in range(n):
            plant.set_inputs()

    def item_copy():
        for _ in range(n):
            row[3] = row[20]

    def block_copy():
        for k in range(n):
            block[k & 4095] = row

    def empty():
        for _ in range(n):
            pass

    cases = {"do_step": master_step, "doStep, fmpy's function (argtypes)": fmpy_step,
             "doStep, partial, shared time": partial_do_step, "loop with time": loop_with_time,
             "get_outputs": get_outputs, "getReal, partial": partial_get_outputs, "set_inputs": set_inputs, "row item copy": item_copy,
             "row into block": block_copy, "empty loop": empty}
    best = {}
    for r in range(repeats):
        for name, case in (cases.items() if r % 2 == 0 else reversed(cases.items())):
            start = clock()
            case()
            best[name] = min(best.get(name, float("inf")), (clock() - start) / n * 1e6)
    status = source.do_step(clock_of["k"] * h, h)
    for instance in instances.values():
        instance.terminate_and_free()
    if status != 0:
        raise RuntimeError(f"DisturbanceSource: fmi2DoStep returned {status} in the call-cost measurement")
    for name in ("do_step", "doStep, fmpy's function (argtypes)", "doStep, partial, shared time"):
        best[name] -= best["loop with time"]
    for name in ("get_outputs", "getReal, partial", "set_inputs", "row item copy", "row into block"):
        best[name] -= best["empty loop"]
    return best


class Worker:
    """A Python process of one tree's master (for (g))."""

    def __init__(self, tree: Path, workdir: Path, clock_name: str):
        env = dict(os.environ, PYTHONPATH=str(tree / "src"))
        self.process = subprocess.Popen([sys.executable, "-c", WORKER, clock_name], env=env, cwd=workdir, text=True,
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.package = Path(self.process.stdout.readline().strip())
        if not self.package.is_relative_to(tree):
            raise RuntimeError(f"worker for {tree} imported ehsfmu from {self.package}")

    def seconds(self, ssp: Path, stop: float) -> float:
        self.process.stdin.write(f"{ssp} {stop!r}\n")
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"worker {self.package} ended")
        return float(line)

    def marginal(self, ssp: Path, stop: float) -> tuple[float, float]:
        """(seconds of a SMALL-step run, seconds of run(stop)), one after the other."""
        return self.seconds(ssp, SMALL * STEP), self.seconds(ssp, stop)

    def close(self):
        self.process.stdin.close()
        self.process.wait(timeout=60)


# ---- extras -------------------------------------------------------------------------------------

def trivial_package(workdir: Path) -> Path:
    """The project's SSD with every FMU replaced by a trivial pythonfmu one with the same inputs and outputs.

    The trivial FMUs' Linux binary is the status layer, as in the pythonfmu edition: pythonfmu's binary
    alone writes into freed memory when the process exits (``fmi2_status_layer.c``, point 4).
    """
    from pythonfmu import FmuBuilder

    from ehsfmu.fmi.pythonfmu_edition import compile_status_layer, repack

    layer = compile_status_layer(workdir)

    def with_layer(fmu: Path) -> Path:
        if layer is None:  # no C compiler: pythonfmu's binary as it is
            return fmu
        (fmu.parent / "layered").mkdir(exist_ok=True)
        return repack(fmu, fmu.parent / "layered" / fmu.name, layer)

    system = read_ssp(SSP)
    root = ET.parse(ROOT / "ssp" / "EHSForceControl.ssd").getroot()
    fmus = {}
    for component in system.components:
        name = "Trivial" + Path(component.source).stem
        script = workdir / f"{name}.py"
        script.write_text(TRIVIAL.format(name=name, inputs=component.connector_names("input"),
                                         outputs=component.connector_names("output")))
        fmus[component.source] = with_layer(FmuBuilder.build_FMU(script, dest=workdir, needsExecutionTool=False))
    for element in root.iter(f"{{{NS['ssd']}}}Component"):
        element.set("source", f"resources/{fmus[element.get('source')].name}")
        for bindings in element.findall("ssd:ParameterBindings", NS):
            element.remove(bindings)
        connectors = element.find("ssd:Connectors", NS)
        for connector in list(connectors):
            if connector.get("kind") == "parameter":
                connectors.remove(connector)
    package = workdir / "Trivial.ssp"
    with zipfile.ZipFile(package, "w") as archive:
        archive.writestr("SystemStructure.ssd", ET.tostring(root, xml_declaration=True, encoding="UTF-8"))
        for fmu in fmus.values():
            archive.write(fmu, f"resources/{fmu.name}")
    return package


def trivial_floor(package: Path, stop: float) -> float:
    with CoSimulation(package) as cosim:
        cosim.run(step=STEP, stop=SMALL * STEP)
        start = clock()
        cosim.run(step=STEP, stop=stop)
        return (clock() - start) / int(round(stop / STEP)) * 1e6


def fmpy_simulate_ssp() -> float:
    from fmpy.ssp.simulation import simulate_ssp

    start = clock()
    simulate_ssp(str(NATIVE_SSP), stop_time=STOP, step_size=STEP)
    return (clock() - start) / STEPS * 1e6


def peak_rss_of_child(steps: int) -> tuple[float, float]:
    """(wall time [s] of run(), peak RSS [MB]) of a native run of ``steps`` in a fresh process."""
    code = (f"import sys, time; sys.path.insert(0, {str(ROOT / 'src')!r});"
            "from ehsfmu.cosim.master import CoSimulation;"
            f"c = CoSimulation({str(NATIVE_SSP)!r}, 'fig3');"
            f"t = time.perf_counter(); r = c.run(step={STEP}, stop={steps * STEP});"
            "import resource; rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss;"
            "print(time.perf_counter() - t, rss); c.close()")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    seconds, rss = out.split()
    return float(seconds), float(rss) / 1024.0


# ---- the report ---------------------------------------------------------------------------------

def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {platform.machine()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def fmt(value, digits=2):
    if value is None:
        return "-"
    if value >= 100:
        return f"{value:.0f}"
    if value >= 10:
        return f"{value:.1f}"
    return f"{value:.{digits}f}"


def parse_arguments() -> argparse.Namespace:
    global clock
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=None, help="rounds of measurement (default 5, --quick 2)")
    parser.add_argument("--pairs", type=int, default=None,
                        help="old/new pairs per round and kind of FMU in (g) (default 8, --quick 2)")
    parser.add_argument("--g-stop", type=float, default=None,
                        help="simulated time of each run in (g) [s] (default 0.5, --quick 0.2)")
    parser.add_argument("--pythonfmu-stop", type=float, default=None,
                        help="simulated time of the pythonfmu runs [s] (default 1, --quick 0.5)")
    parser.add_argument("--clock", choices=tuple(CLOCKS), default="cpu",
                        help="the process's CPU time (default; libcosim: of all its threads) or wall-clock time")
    parser.add_argument("--quick", action="store_true", help="2 rounds, 0.5 s pythonfmu runs")
    parser.add_argument("--base", type=Path, default=Path("/work/base"), help="the old tree for (g)")
    parser.add_argument("--no-base", action="store_true", help="skip (g)")
    parser.add_argument("--no-libcosim", action="store_true", help="skip (e)")
    parser.add_argument("--extras", action="store_true", help="fmpy simulate_ssp, trivial pythonfmu floor, scaling")
    parser.add_argument("--output", type=Path, default=ROOT / "benchmarks" / "results.md")
    parser.add_argument("--json", type=Path, default=None, help="also write every sample to this JSON file")
    args = parser.parse_args()
    clock = CLOCKS[args.clock]
    args.rounds = args.rounds or (2 if args.quick else 5)
    args.pairs = args.pairs or (2 if args.quick else 8)
    args.g_stop = args.g_stop or (0.2 if args.quick else 0.5)
    args.pythonfmu_stop = args.pythonfmu_stop or (0.5 if args.quick else 1.0)
    for package in (SSP, NATIVE_SSP):
        if not package.is_file():
            sys.exit(f"{package}: build it first with: python build_fmu.py")
    args.base_ssp = args.base / "ssp" / "EHSForceControl.ssp"
    args.use_base = not args.no_base
    if args.use_base and not args.base_ssp.is_file():
        print(f"(g) skipped: {args.base_ssp} missing (build it in {args.base})", file=sys.stderr)
        args.use_base = False
    args.use_libcosim = not args.no_libcosim
    if args.use_libcosim:
        from ehsfmu.cosim.libcosim_engine import libcosim_available

        args.use_libcosim = libcosim_available()
    return args


def measure_floors(samples, notes, floor, fmu_dir, clock_name) -> None:
    """One round of (a), (a') and (f): the C programs."""
    models = bench_native.run_models(floor, 3, clock_name)
    samples.add("a", models["models.ns_per_step.median"] / 1e3)
    samples.add("a.min", models["models.ns_per_step.min"] / 1e3)
    notes["a.max_error"] = models["models.max_error"]
    fmi = bench_native.run_fmi(floor, fmu_dir, 3, clock_name)
    samples.add("a'", fmi["fmi.loop.ns_per_step.median"] / 1e3)
    samples.add("a'.min", fmi["fmi.loop.ns_per_step.min"] / 1e3)
    notes["a'.max_error"] = fmi["fmi.loop.max_error"]
    notes["fmi"] = fmi
    for name in ("reference", "disturbance", "plant", "controller"):
        for what in ("call", "access", "dostep"):
            if f"fmi.{name}.{what}_ns.median" in fmi:
                samples.add(f"f.{name}.{what}", fmi[f"fmi.{name}.{what}_ns.median"] / 1e3)
                samples.add(f"f.{name}.{what}.min", fmi[f"fmi.{name}.{what}_ns.min"] / 1e3)


def measure_masters(samples, timers, py_stop) -> None:
    """One round of (b), (b') and (c): the master in this process."""
    native, compiled, pythonfmu = timers
    for _ in range(3):  # the headline figure: three samples a round
        loop, total = native.loop(STOP)
        samples.add("b.loop", loop)
        samples.add("b.execute", total)
        samples.add("b.run", native.run(STOP)[0])
        loop, total = compiled.loop(STOP)
        samples.add("b'.loop", loop)
        samples.add("b'.run", compiled.run(STOP)[0])
    loop, total = pythonfmu.loop(py_stop)
    samples.add("c.loop", loop)
    samples.add("c.run", pythonfmu.run(py_stop)[0])


def measure_old_and_new(samples, workers, round_index, pairs, base_ssp, g_stop) -> None:
    """One round of (g): old then new, then new then old, so that a drift of the machine's speed cancels."""
    g_steps = int(round(g_stop / STEP))
    for p in range(pairs):
        for kind, old_ssp, new_ssp in (("pythonfmu", base_ssp, SSP), ("native", NATIVE_SSP, NATIVE_SSP)):
            order = (("old", old_ssp), ("new", new_ssp))
            pair = {}
            for tree, ssp in (order if (round_index + p) % 2 == 0 else order[::-1]):
                short, full = workers[tree].marginal(ssp, g_stop)
                samples.add(f"g.{kind}.{tree}.short", short)
                samples.add(f"g.{kind}.{tree}.full", full)
                pair[tree] = (full - short) / (g_steps - SMALL) * 1e6
                samples.add(f"g.{kind}.{tree}", pair[tree])
            samples.add(f"g.{kind}.ratio", pair["new"] / pair["old"])


def measure_extras(trivial, py_stop) -> list:
    """fmpy's simulate_ssp, the trivial pythonfmu floor, and the memory of long runs."""
    extras = [("fmpy.ssp.simulation.simulate_ssp, native package (Jacobi, its own loop, incl. loading)",
               fmpy_simulate_ssp()),
              (f"master with trivial pythonfmu FMUs (the pythonfmu floor), {py_stop:g} s", trivial_floor(trivial, py_stop))]
    columns = 1 + sum(len(c.connector_names(kind)) for c in read_ssp(NATIVE_SSP).components
                      for kind in ("input", "output"))
    for n in (10_000, 100_000, 1_000_000):
        seconds, rss = peak_rss_of_child(n)
        extras.append((f"run() of {n} steps, native, fresh process: {seconds:.2f} s wall, peak RSS "
                       f"{rss:.0f} MB (the in-memory result is {(n + 1) * columns * 8 / 1e6:.0f} MB)", seconds / n * 1e6))
    return extras


def measure(args) -> tuple:
    """Measuring: every round of every figure; returns (samples, notes, extras)."""
    workdir = Path(tempfile.mkdtemp(prefix="ehsfmu_bench_"))
    samples, notes, extras = Samples(), {}, []
    try:
        # Build before any FMU runs here: afterwards `import pythonfmu` can resolve to the copy
        # embedded in an FMU's resources, which has no binaries to put in a new FMU.
        trivial = trivial_package(workdir) if args.extras else None
        floor = bench_native.build(workdir / "floor", NATIVE_SSP)
        fmu_dir = bench_native.unzip_fmus(NATIVE_SSP, workdir / "floor" / "fmus")
        timers = (MasterTimer(NATIVE_SSP, compiled=False), MasterTimer(NATIVE_SSP, compiled=True), MasterTimer(SSP))
        notes["b.max_error"] = max_error(timers[0].run(STOP)[1])
        workers = {}
        if args.use_base:
            workers = {"old": Worker(args.base, workdir, args.clock), "new": Worker(ROOT, workdir, args.clock)}
        for r in range(args.rounds):
            print(f"round {r + 1}/{args.rounds}", flush=True)
            measure_floors(samples, notes, floor, fmu_dir, args.clock)
            measure_masters(samples, timers, args.pythonfmu_stop)
            if r < 3:  # 6 s each: three samples are enough
                samples.add("d", scipy_time())
            if args.use_libcosim:
                us, notes["e.max_error"] = libcosim_marginal()
                samples.add("e", us)
                samples.add("e'", libcosim_own_loop())
            for name, us in python_call_costs().items():
                samples.add(f"h.{name}", us)
            if workers:
                measure_old_and_new(samples, workers, r, args.pairs, args.base_ssp, args.g_stop)
        for worker in workers.values():
            worker.close()
        for timer in timers:
            timer.close()
        if args.extras:
            extras = measure_extras(trivial, args.pythonfmu_stop)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    notes["g_steps"] = int(round(args.g_stop / STEP))
    return samples, notes, extras


def main():
    args = parse_arguments()
    started, load_before = datetime.datetime.now(), os.getloadavg()
    samples, notes, extras = measure(args)
    text = report(samples, notes, extras, args, args.rounds, args.pairs, args.pythonfmu_stop, started, load_before,
                  args.use_base, args.use_libcosim)
    args.output.write_text(text)
    if args.json:
        import json

        args.json.write_text(json.dumps({"samples_us_per_step": samples, "notes": notes, "extras": extras}, indent=1))
    print(text)
    print(args.output)


def report(samples, notes, extras, args, rounds, pairs, py_stop, started, load_before, use_base,
           use_libcosim) -> str:
    """Reporting: the whole results.md from the samples of :func:`measure`."""
    a, a_fmi, b = samples.min("a"), samples.min("a'"), samples.min("b.loop")
    lines = figure_table(samples, notes, args, rounds, pairs, py_stop, started, load_before, use_base, use_libcosim)
    lines += ratio_lines(samples, notes, use_base, use_libcosim)
    lines += old_new_lines(samples, notes, use_base)
    lines += breakdown(samples, notes, b, a, a_fmi)
    if extras:
        lines += ["## Extras", "", f"| run | µs per step ({args.clock} time; wall time for the fresh-process runs) |",
                  "|---|---:|"]
        lines += [f"| {label} | {fmt(us)} |" for label, us in extras]
        lines.append("")
    return "\n".join(lines) + "\n"


def figure_table(samples, notes, args, rounds, pairs, py_stop, started, load_before, use_base,
                 use_libcosim) -> list[str]:
    """The header, the summary and the table of every figure (medians and mins)."""
    m, lo = samples.median, samples.min
    fmi = notes.get("fmi", {})
    e_a, e_fmi, e_b = notes["a.max_error"], notes["a'.max_error"], notes["b.max_error"]

    def stepping(us, steps=STEPS):
        return f"{us * steps / 1e6:.3g}" if us is not None else "-"

    def row(label, key, note=""):
        return f"| {label} | {fmt(m(key))} | {fmt(lo(key))} | {stepping(m(key))} | {note} |"

    py_steps = int(round(py_stop / STEP))
    clock_text = ("CPU time of the process (its threads together for libcosim): the time the process "
                  "waits for a core on the shared machine is left out" if args.clock == "cpu" else "wall-clock time")
    command = " ".join(["python benchmarks/bench_cosim.py", *sys.argv[1:]])
    lines = [
        "# Benchmark: co-simulation throughput of the fig3 loop", "",
        f"Machine: {machine()}. Run {started:%Y-%m-%d %H:%M}: `{command}`, {rounds} rounds; load average "
        f"{load_before[0]:.2f} at the start, {os.getloadavg()[0]:.2f} at the end (a shared machine). "
        f"Clock: {clock_text}.", "",
        f"fig3 scenario (r = 1200 + 200 sin 2t, HOSMC, Gauss-Seidel), h = {STEP:g} s. Every figure is per "
        "communication step, the median and the min over the rounds (one sample of each figure per round, "
        "the figures interleaved; a C sample is itself the median of 3 runs of 1e5 steps). \"10 s run\": the "
        "median times 1e5 steps, the stepping time of the 10 s scenario.", "",
        *summary(samples, notes, use_base), "",
        "| | µs per step, median | min | 10 s run [s] | note |", "|---|---:|---:|---:|---|",
        row("(a) physical floor: C loop on the model functions (`fig3_floor.c models`)", "a",
            f"max \\|e\\| after 2 s = {e_a:.5g} N"),
        row("(a') FMI floor: the master's loop in C over the native FMUs (`fig3_floor.c fmi`)", "a'",
            f"max \\|e\\| = {e_fmi:.5g} N"),
        row("(b) master + native FMUs: step loop (`execute`, no sinks)", "b.loop",
            f"max \\|e\\| = {e_b:.5g} N; target ≤ {TARGET_MASTER_US:g} µs"),
        row("(b) master + native FMUs: whole `execute` (instantiate, initialize, loop)", "b.execute"),
        row("(b) master + native FMUs: whole `run` (in-memory result)", "b.run"),
        row("(b') master + native FMUs, compiled step loop (`ehsfmu.cosim.stepper`, the default): step loop",
            "b'.loop", f"target ≤ {TARGET_MASTER_US:g} µs"),
        row("(b') master + native FMUs, compiled step loop: whole `run` (in-memory result)", "b'.run"),
        row(f"(c) master + pythonfmu FMUs: step loop ({py_stop:g} s)", "c.loop"),
        row(f"(c) master + pythonfmu FMUs: whole `run` ({py_stop:g} s)", "c.run"),
        row("(d) monolithic scipy solve, DOP853 rtol 1e-8, output every 1e-3 s (per 1e-4 s simulated)", "d",
            f"{len(samples.get('d', []))} samples"),
    ]
    if use_libcosim:
        lines += [row("(e) libcosim + native FMUs, `simulate_ssp_libcosim` (marginal per step)", "e",
                      f"Jacobi; Python reads every output at every step; max \\|e\\| = {notes['e.max_error']:.5g} N"),
                  row("(e') libcosim + native FMUs, its own loop (`simulate_until`, no observer)", "e'", "Jacobi")]
    else:
        lines.append("| (e) libcosim | - | - | - | libcosimpy not installed or skipped |")
    controller_steps = int(fmi.get("fmi.controller.replay_steps", 0))
    lines += [row("(f) native HOSMCController in C: fmi2SetReal(5 inputs) + fmi2DoStep + fmi2GetReal(5 outputs)",
                  "f.controller.call", f"{controller_steps:.0e} steps per sample; target ≤ {TARGET_CONTROLLER_US:g} µs"),
              row("(f) native HOSMCController in C: fmi2DoStep alone (inputs held)", "f.controller.dostep",
                  f"{int(fmi.get('fmi.controller.dostep_steps', 0)):.0e} steps per sample")]
    if use_base:
        g_steps = notes["g_steps"]
        for kind, what in (("pythonfmu", "its pythonfmu FMUs"), ("native", "native FMUs")):
            for tree in ("old", "new"):
                lines.append(f"| (g) {tree} master + {what} (`run`, marginal, {g_steps} steps) | "
                             f"{fmt(m(f'g.{kind}.{tree}'))} | {fmt(g_min(samples, kind, tree, g_steps))} | "
                             f"{stepping(m(f'g.{kind}.{tree}'))} | {len(samples[f'g.{kind}.{tree}'])} runs |")
    lines += ["", f"Run lengths: (a), (a'), (b), (d), (e) 10 s (1e5 steps); (c) {py_steps} steps; (g) "
              f"{notes.get('g_steps', 0)} steps, {pairs} interleaved old/new pairs per round and kind of FMU. "
              f"\"Marginal\": a run minus a {SMALL}-step run, so loading, instantiation and initialization cancel "
              "(for (g) the min column is (min of the runs - min of the short runs) / steps). Loading "
              "(`CoSimulation(...)`, unzipping) is outside every figure.", ""]

    return lines


def ratio_lines(samples, notes, use_base, use_libcosim) -> list[str]:
    """The ratios of the mins of this run."""
    m, lo = samples.median, samples.min
    a, a_fmi, b = lo("a"), lo("a'"), lo("b.loop")
    ratios = [("(b) loop / (a): master + native over the physical floor", b, a),
              ("(b) loop / (a'): master + native over the FMI floor in C", b, a_fmi),
              ("(a') / (a): the FMI harness and the row over the bare model calls", a_fmi, a),
              ("(c) loop / (b) loop: pythonfmu over native FMUs, same master", lo("c.loop"), b),
              ("(d) / (b) loop: monolithic scipy over master + native", lo("d"), b)]
    if use_libcosim:
        ratios += [("(e) / (b) loop: libcosim via simulate_ssp_libcosim over master + native", lo("e"), b),
                   ("(e') / (b) loop: libcosim's own loop over master + native", lo("e'"), b)]
    lines = ["## Ratios (of the mins of this run)", "",
              "The min is the measure of every ratio: on the shared machine a run is only ever slowed down, and the "
              "fastest of several is the least disturbed (as `timeit` recommends).", "",
              "| ratio | value |", "|---|---:|"]
    lines += [f"| {label} | {x / y:.2f} |" for label, x, y in ratios if x is not None and y]
    if use_base:
        for kind, what in (("pythonfmu", "each with its own pythonfmu FMUs"), ("native", "the same native FMUs")):
            ratio = samples[f"g.{kind}.ratio"]
            lines.append(f"| (g) new / old master, {what}: of the mins; median of {len(ratio)} paired ratios "
                         f"(their range {min(ratio):.2f} to {max(ratio):.2f}) | {g_ratio(samples, kind, notes):.3f}; "
                         f"{m(f'g.{kind}.ratio'):.3f} |")
    return lines


def old_new_lines(samples, notes, use_base) -> list[str]:
    """max |e| of the three loops, and (g): the refactored master against the old one."""
    e_a, e_fmi, e_b = notes["a.max_error"], notes["a'.max_error"], notes["b.max_error"]
    lines = []
    lines += ["", f"max \\|e\\| after 2 s: (a) {e_a!r}, (a') {e_fmi!r}, (b) {e_b!r} N: "
              + ("identical to the last digit." if e_a == e_fmi == e_b else "**not identical**."), ""]
    if use_base:
        verdicts = []
        for kind in ("pythonfmu", "native"):
            ratio = g_ratio(samples, kind, notes)
            verdicts.append(f"{kind} {ratio:.3f}, " + ("within 5 %" if abs(ratio - 1) <= 0.05 else
                                                       "faster by more than 5 %" if ratio < 1 else "**slower by more than 5 %**"))
        spread = max(max(samples[f"g.{k}.ratio"]) - min(samples[f"g.{k}.ratio"]) for k in ("pythonfmu", "native"))
        lines += ["(g), the refactor of the master into phases: new / old (of the mins) = " + "; ".join(verdicts) + ". "
                  "The ratio of the mins is the measure: on this shared machine a run is only ever slowed down (the "
                  f"paired ratios spread over {spread:.2f}), and the fastest runs of each side are those least "
                  "disturbed. The pythonfmu pair compares each tree with its own FMUs, whose Python code is that "
                  "of their tree (a pythonfmu FMU imports `ehsfmu` from the process that loads it, and each worker "
                  "runs one tree); the native pair runs both masters on the same binaries, so it isolates the master.",
                  ""]
        steps = notes["g_steps"]
        fmu_cost = {tree: g_min(samples, "pythonfmu", tree, steps) - g_min(samples, "native", tree, steps)
                    for tree in ("old", "new")}
        lines += [f"The pythonfmu FMUs' own cost per step, (g) pythonfmu - (g) native with the same master (the same "
                  f"FMI calls): old tree {fmu_cost['old']:.1f} µs, new tree {fmu_cost['new']:.1f} µs "
                  f"({fmu_cost['new'] / fmu_cost['old']:.2f}×); the masters' own: old {g_min(samples, 'native', 'old', steps):.1f}"
                  f" µs, new {g_min(samples, 'native', 'new', steps):.1f} µs. (The new tree's pythonfmu FMUs run the "
                  "Python of the working tree, edits in progress included.)", ""]
    return lines


def g_min(samples, kind, tree, steps) -> float:
    """µs per step of (g) from the fastest runs: (min of the runs - min of the short runs) / steps."""
    return (min(samples[f"g.{kind}.{tree}.full"]) - min(samples[f"g.{kind}.{tree}.short"])) / (steps - SMALL) * 1e6


def g_ratio(samples, kind, notes) -> float:
    """new / old of (g), from the fastest runs of each."""
    steps = notes["g_steps"]
    return g_min(samples, kind, "new", steps) / g_min(samples, kind, "old", steps)


def summary(samples, notes, use_base) -> list[str]:
    """The figures against their targets, in a few lines."""
    m = samples.min
    a, a_fmi, b, f = m("a"), m("a'"), m("b.loop"), m("f.controller.call")
    e_a, e_fmi, e_b = notes["a.max_error"], notes["a'.max_error"], notes["b.max_error"]
    b_compiled = m("b'.loop")
    lines = [
        "Summary:", "",
        "Figures are the mins over the rounds (see the ratios below for why); the table has the medians too.", "",
        f"- master + native FMUs with the compiled step loop (b', the default): **{b_compiled:.2f} µs per step** "
        f"({b_compiled * STEPS / 1e6:.2f} s of stepping for 10 s), "
        f"{'meeting' if b_compiled <= TARGET_MASTER_US else '**missing**'} the target of {TARGET_MASTER_US:g} µs; "
        f"{b_compiled / a_fmi:.1f}× the FMI floor in C (a') and {b / b_compiled:.1f}× faster than the Python loop.",
        f"- master + native FMUs, Python step loop (b): **{b:.1f} µs per step** ({b * STEPS / 1e6:.2f} s of stepping "
        f"for 10 s), {'meeting' if b <= TARGET_MASTER_US else '**missing**'} the target; "
        f"{b / a:.0f}× the physical floor (a) = {a:.2f} µs and {b / a_fmi:.0f}× the FMI floor in C (a') = {a_fmi:.2f} µs: "
        f"{(b - a_fmi) / b * 100:.0f} % of (b) is the Python loop (see below).",
        f"- one native controller step in C (f): **{f:.2f} µs** (set + doStep + get), "
        f"{'within' if f <= TARGET_CONTROLLER_US else '**above**'} the target of {TARGET_CONTROLLER_US:g} µs.",
        f"- max |e| after 2 s: {e_a!r} N in the C floor, {e_fmi!r} N through FMI in C, {e_b!r} N in the "
        "co-simulation: " + ("bit-identical." if e_a == e_fmi == e_b else "**different**.")]
    if use_base:
        lines.append(f"- the refactored master against the old one (g): new / old = {g_ratio(samples, 'native', notes):.3f} "
                     f"on the same native FMUs, {g_ratio(samples, 'pythonfmu', notes):.3f} with each tree's pythonfmu "
                     f"FMUs (ratios of the fastest runs; medians of the paired ratios "
                     f"{samples.median('g.native.ratio'):.3f} and {samples.median('g.pythonfmu.ratio'):.3f}; 5 % allowed).")
    return lines


def breakdown(samples, notes, b, a, a_fmi) -> list[str]:
    """Where the time of (b) goes, and what would take it closer to the floor (mins throughout)."""
    m = samples.min
    names = ("reference", "disturbance", "plant", "controller")
    per_fmu = [(name, m(f"f.{name}.call"), m(f"f.{name}.access"), m(f"f.{name}.dostep")) for name in names]
    raw = sum(call for _, call, _, _ in per_fmu if call is not None)
    h = {k[2:]: m(k) for k in samples if k.startswith("h.")}
    # per step: reference and disturbance do_step + get_outputs, plant and controller set_inputs + do_step +
    # get_outputs; 8 connections (plant 3, controller 5); one row into the block. The C work of the calls
    # (in (a')) is taken out of the Python-side costs.
    calls, copies = 10, 8
    c_step, c_access = m("f.disturbance.dostep") or 0.0, m("f.disturbance.access") or 0.0
    python_calls = 4 * (h["do_step"] - c_step) + 4 * h["get_outputs"] + 2 * h["set_inputs"] - 4 * c_access
    h_fmpy = h["doStep, fmpy's function (argtypes)"]
    accounted = {"the FMUs' work and the FMI harness in C, (a')": a_fmi,
                 f"{calls} FMI calls from Python (the instances' methods and ctypes, C work excluded)": python_calls,
                 f"{copies} connections copied as numpy items": copies * h["row item copy"],
                 "the row copied into the block": h["row into block"]}
    rest = b - sum(accounted.values())
    lines = ["## Where the time of (b) goes", "",
             "Each native FMU alone in C, on the inputs it received in the fig3 loop (replayed, so it follows the "
             "same trajectory; µs per step, min over the rounds):", "",
             "| FMU | set + doStep + get | set + get | doStep alone |", "|---|---:|---:|---:|"]
    lines += [f"| {name} | {fmt(c, 3)} | {fmt(x, 3)} | {fmt(d, 3)} |" for name, c, x, d in per_fmu]
    lines += [f"| sum | {fmt(raw, 3)} | | |", "",
              "From Python, the master's own instances (min over interleaved repeats, the loop's own cost "
              f"subtracted; µs per call): `do_step` {h['do_step']:.3f} (native DisturbanceSource, whose C work is "
              f"{c_step:.3f}), `get_outputs` {h['get_outputs']:.3f} (2 outputs), `set_inputs` {h['set_inputs']:.3f} "
              f"(EHSPlant, 3 inputs). The same doStep through fmpy's raw function with its declared `argtypes` (as "
              f"the old master calls it) {h_fmpy:.3f}; through a `functools.partial` of the loop's function with a "
              f"time object shared by all components {h['doStep, partial, shared time']:.3f}; the getReal as a "
              f"partial {h['getReal, partial']:.3f}. "
              f"A numpy item copy `row[i] = row[j]` {h['row item copy']:.3f}; the row into the block "
              f"{h['row into block']:.3f}.", "",
              f"An account of one step of (b) = {b:.2f} µs:", "", "| part | µs per step | share |", "|---|---:|---:|"]
    lines += [f"| {label} | {us:.2f} | {us / b * 100:.0f} % |" for label, us in accounted.items()]
    lines += [f"| the rest: the interpreter running the loop (iteration, unpacking, attribute look-ups, status "
              f"tests) | {rest:.2f} | {rest / b * 100:.0f} % |", "",
              f"So the Python side of the loop is {b - a_fmi:.2f} µs of the {b:.2f} µs, "
              f"**{(b - a_fmi) / b * 100:.0f} %**; the FMUs' own work is {a_fmi / b * 100:.0f} %.", ""]
    floor_calls = python_calls
    step_gain = h["do_step"] - h["doStep, partial, shared time"]
    get_gain = h["get_outputs"] - h["getReal, partial"]
    saving = 4 * step_gain + 6 * get_gain
    b_compiled = samples.min("b'.loop")
    lines += [
        "## What would take (b) closer to the floor", "",
        (f"(b) = {b:.1f} µs per step {'meets' if b <= TARGET_MASTER_US else 'misses'} the target of "
         f"{TARGET_MASTER_US:g} µs ({b * STEPS / 1e6:.2f} s of stepping for the 10 s scenario, against "
         f"{a_fmi * STEPS / 1e6:.3f} s for the FMI floor (a') and {a * STEPS / 1e6:.3f} s for the physical floor (a)). "
         f"The ten FMI calls from Python alone cost about {floor_calls:.1f} µs per step: while Python makes the FMI "
         "calls of every step, no rewrite of the loop in Python gets much below that, whatever the FMUs cost."), "",
        f"- **The compiled step loop** (`ehsfmu.cosim.stepper`, the master's default where the FMUs report "
        f"failures by status): (b') = {b_compiled:.2f} µs per step against (a') = {a_fmi:.2f} µs. The "
        "master hands `stepper.c` its plan once (per component in stepping order: the FMU's set/doStep/get "
        "function pointers and instance, value references, the row's columns of its inputs and outputs, the "
        "connections with factor and offset) and calls it once per block of rows (`BLOCK_ROWS` = 4096): one "
        "foreign call per 4096 steps instead of ten per step; on a failure it returns the component, step and "
        "status of the failing call and the error path stays in Python. pythonfmu FMUs keep the Python loop "
        "(they may report a refused step only through their log) and gain nothing from it anyway ((c) is "
        "their Python doStep).",
        f"- **Without C**: the calls are already raw ctypes calls on pre-built "
        "arguments; what is left per call is the Python frame of the instance method (and, in `do_step`, two "
        "ctypes `.value` assignments). Bound as `functools.partial`s of the ctypes functions with their "
        "pre-built arguments, and one time object shared by all components (set once per step, the step size "
        f"fixed), a doStep measured {step_gain:.3f} µs less and a getReal/setReal {get_gain:.3f} µs less: "
        f"{saving:.2f} µs per step (4 doSteps, 6 gets and sets), which would bring (b) to about "
        f"{b - saving:.1f} µs. Further, smaller: skip the fmi2GetReal of outputs that are neither connected nor "
        "recorded; copy a component's connections with one `numpy.take`/`put` (or a slice where they are "
        f"contiguous) instead of one item copy each ({h['row item copy']:.3f} µs a copy, {copies} per step). Ten "
        "foreign calls per step and the loop's bookkeeping remain.",
        f"- The FMUs themselves are close to the physical floor: (a') / (a) = {a_fmi / a:.2f}, the harness's per-step "
        "checks, the instance backup (a memcpy that makes a discarded step restorable) and the variable-table "
        f"look-ups of fmi2SetReal/fmi2GetReal add {a_fmi - a:.2f} µs per step in all.", ""]
    return lines


if __name__ == "__main__":
    main()
