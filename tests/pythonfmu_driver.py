"""Runs pythonfmu FMUs, a fresh forked process per run, for tests/test_pythonfmu_process.py.

Usage: ``python pythonfmu_driver.py FMU_DIR MODE RUNS_JSON``; MODE is ``simulate_fmu``
(fmpy's), ``freed`` (FMU2Slave, each FMU freed and its folder deleted before the next
loads) or ``alive`` (FMU2Slave, every FMU kept and stepped again after the last loaded);
RUNS_JSON a list of lists of FMU names. Prints one JSON line: by run (the names joined by
commas), for every FMU its output rows and whether all the ``ehsfmu`` code its script
runs comes from its own folder (``{"rows": [...], "own_code": true}``), or
``{"error": message}``, also for a run whose process does not exit cleanly (each ends as
a script ends, without ``os._exit``). It imports fmpy, never ``ehsfmu``: the FMUs must
run on the copies they ship, as in a host that has no ehsfmu.
"""
from __future__ import annotations

import gc
import json
import os
import shutil
import sys
from pathlib import Path

#: Communication step and number of steps of every run.
STEP, STEPS = 1e-4, 20


def _outputs_of(description):
    return [v for v in description.modelVariables if v.causality == "output"]


def _inputs_of(description) -> dict[str, float]:
    """A value for every input, so that every output moves: 0.1, 0.2, ... in the declared order."""
    inputs = [v for v in description.modelVariables if v.causality == "input"]
    return {v.name: 0.1 * (index + 1) for index, v in enumerate(inputs)}


def _runs_own_code(name: str) -> bool:
    """Whether every ``ehsfmu`` function the FMU's script uses was loaded from the FMU's own folder."""
    script = sys.modules[name]
    folder = Path(script.__file__).resolve().parent
    files = set()
    for value in vars(script).values():
        if not (getattr(value, "__module__", None) or "").startswith("ehsfmu."):
            continue
        functions = [value] if hasattr(value, "__code__") else \
            [f for f in vars(value).values() if hasattr(f, "__code__")] if isinstance(value, type) else []
        files |= {Path(f.__code__.co_filename).resolve() for f in functions}
    return bool(files) and all(file.is_relative_to(folder) for file in files)


def _simulate_fmu(fmu_dir: Path, names: list[str]) -> dict:
    from fmpy import read_model_description, simulate_fmu

    results = {}
    for name in names:
        fmu = str(fmu_dir / f"{name}.fmu")
        result = simulate_fmu(fmu, stop_time=STEP * STEPS, step_size=STEP, output_interval=STEP,
                              start_values=_inputs_of(read_model_description(fmu)))
        results[name] = {"rows": [list(map(float, row)) for row in result.tolist()],
                         "own_code": _runs_own_code(name)}
    return results


class _Slave:
    """One FMU through fmpy's FMU2Slave: extracted, instantiated, initialized."""

    def __init__(self, fmu: Path):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.folder = extract(str(fmu))
        description = read_model_description(str(fmu))
        self.references = [v.valueReference for v in _outputs_of(description)]
        self.slave = FMU2Slave(guid=description.guid, unzipDirectory=self.folder,
                               modelIdentifier=description.coSimulation.modelIdentifier,
                               instanceName=fmu.stem)
        self.slave.instantiate()
        inputs = _inputs_of(description)
        names = {v.name: v.valueReference for v in description.modelVariables}
        self.slave.setReal([names[n] for n in inputs], list(inputs.values()))
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.step = 0
        self.rows = [self.slave.getReal(self.references)]

    def advance(self, steps: int) -> None:
        for _ in range(steps):
            self.slave.doStep(currentCommunicationPoint=self.step * STEP, communicationStepSize=STEP)
            self.step += 1
            self.rows.append(self.slave.getReal(self.references))

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.folder, ignore_errors=True)


def _slaves(fmu_dir: Path, names: list[str], keep_alive: bool) -> dict:
    results, alive = {}, []
    for name in names:
        slave = _Slave(fmu_dir / f"{name}.fmu")
        slave.advance(STEPS // 2 if keep_alive else STEPS)
        own_code = _runs_own_code(name)
        if keep_alive:
            alive.append((slave, own_code))
        else:
            slave.free()
            results[name] = {"rows": slave.rows, "own_code": own_code}
    for slave, _ in alive:  # every FMU steps on after the last one loaded
        slave.advance(STEPS - STEPS // 2)
    for (slave, own_code), name in zip(alive, names):
        slave.free()
        results[name] = {"rows": slave.rows, "own_code": own_code}
    return results


def _child(fmu_dir: Path, mode: str, names: list[str], pipe: int) -> None:
    try:
        if mode == "simulate_fmu":
            report = _simulate_fmu(fmu_dir, names)
        else:
            report = _slaves(fmu_dir, names, keep_alive=mode == "alive")
    except Exception as error:  # reported to the test, which names the pair
        report = {"error": f"{type(error).__name__}: {error}"}
    os.write(pipe, json.dumps(report).encode())
    os.close(pipe)
    # the interpreter's own exit, as a notebook's or a script's: the FMUs' exit handlers run and must
    # not abort (the parent reads the wait status); the objects alive are frozen, not collected, to
    # keep each of the runs short (ehsfmu.cosim.instances.exit_process does the same)
    gc.freeze()
    sys.exit(0)


def _fork_run(fmu_dir: Path, mode: str, names: list[str]) -> dict:
    reading, writing = os.pipe()
    child = os.fork()
    if child == 0:
        os.close(reading)
        _child(fmu_dir, mode, names, writing)
    os.close(writing)
    chunks = []
    while chunk := os.read(reading, 1 << 16):
        chunks.append(chunk)
    os.close(reading)
    _, status = os.waitpid(child, 0)
    if not chunks:
        return {"error": f"the process died (wait status {status})"}
    if status != 0:
        return {"error": f"the process did not exit cleanly after its run (wait status {status})"}
    return json.loads(b"".join(chunks))


if __name__ == "__main__":
    import fmpy  # noqa: F401  (imported once, before the forks)
    import fmpy.fmi2  # noqa: F401

    if any(name == "ehsfmu" or name.startswith("ehsfmu.") for name in sys.modules):
        sys.exit("the driver must not import ehsfmu")
    folder, run_mode, planned = Path(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
    print(json.dumps({",".join(names): _fork_run(folder, run_mode, names) for names in planned}))
