"""Interoperability figures: libcosim against the master, the C host, the cross-check replay, schema counts.

Run ``python benchmarks/bench_interop.py`` from the project folder after ``python build_fmu.py``
(libcosim needs ``pip install 'ehsfmu[libcosim]'``; the C host needs gcc and a shared libpython).
Prints, from one run on one machine:

1. for each package, fig3 over (0, 5] s at the packages' step (PIOBC: 2.5e-5 s, where a Jacobi
   loop is stable): the RMS difference of F between libcosim and the master (Jacobi, and
   Gauss-Seidel) relative to the RMS of F, the largest difference, and the wall times;
2. the C host (tests/c_host/fmi2_host.c) fed the recorded inputs of the controller: the
   largest relative difference of its outputs to the Python host's;
3. fmpy's ``simulate_fmu`` replaying every FMU's cross-check inputs: the largest difference to
   the reference, and ``fmpy.util.validate_result``;
4. how many SSDs and SSVs validate against the SSP 1.0 schemas;
5. the cost of the FMI status layer: fig3 over 5 s with the FMUs built with and without it,
   alternating, three runs each (median wall times and their ratio).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS  # noqa: E402
from ehsfmu.cosim.libcosim_engine import libcosim_available, simulate_ssp_libcosim  # noqa: E402
from ehsfmu.cosim.master import simulate_ssp  # noqa: E402

PACKAGES = {"EHSForceControl": None, "EHSForceControl_PIOBC": 2.5e-5, "EHSForceControl_PI": None}


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def libcosim_match(stop=5.0):
    if not libcosim_available():
        print("libcosim: libcosimpy not installed")
        return
    print(f"| package | h [s] | RMS(F_libcosim - F_jacobi)/RMS(F) | max diff [N] | vs Gauss-Seidel | "
          f"libcosim [s] | master jacobi [s] |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for stem, step in PACKAGES.items():
        package = ROOT / "ssp" / f"{stem}.ssp"
        start = time.perf_counter()
        theirs = simulate_ssp_libcosim(package, "fig3", stop=stop, step=step)
        middle = time.perf_counter()
        jacobi = simulate_ssp(package, "fig3", stop=stop, step=step, algorithm="jacobi")
        end = time.perf_counter()
        gauss = simulate_ssp(package, "fig3", stop=stop, step=step)
        f_theirs, f_jacobi, f_gauss = theirs["plant.F"][1:], jacobi["plant.F"][1:], gauss["plant.F"][1:]
        print(f"| {stem} | {step or 1e-4:g} | {rms(f_theirs - f_jacobi) / rms(f_jacobi):.3g} "
              f"| {np.abs(f_theirs - f_jacobi).max():.3g} | {rms(f_theirs - f_gauss) / rms(f_gauss):.3g} "
              f"| {middle - start:.1f} | {end - middle:.1f} |")


def c_host(stop=1.0):
    import fmpy
    from fmpy import read_model_description

    if shutil.which("gcc") is None:
        print("C host: needs gcc")
        return
    work = Path(tempfile.mkdtemp())
    host = work / "fmi2_host"
    subprocess.run(["gcc", "-O1", "-std=c99", "-D_POSIX_C_SOURCE=200809L",
                    f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-o", str(host),
                    str(ROOT / "tests" / "c_host" / "fmi2_host.c"), "-ldl"], check=True)
    fmu = ROOT / "fmus" / "HOSMCController.fmu"
    description = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    inputs, outputs = ["F_meas", "F_ref", "dF_ref", "d2F_ref", "d3F_ref"], ["Vin", "xhat1", "xhat2", "xhat3", "s"]
    python_host = simulate_ssp(ROOT / "ssp" / "EHSForceControl.ssp", "fig3", stop=stop)
    zipfile.ZipFile(fmu).extractall(work / "fmu")
    library = work / "fmu" / "binaries" / "linux64" / f"{description.coSimulation.modelIdentifier}.so"
    feed = "\n".join(" ".join(repr(float(python_host[f"controller.{n}"][k])) for n in inputs)
                     for k in range(len(python_host)))
    # a host that knows nothing of Python: the FMU's status layer starts the interpreter
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV")) and k != "LD_PRELOAD"}
    start = time.perf_counter()
    run = subprocess.run([str(host), str(library), description.guid, (work / "fmu" / "resources").as_uri(),
                          "1e-4", ",".join(str(refs[n]) for n in inputs), ",".join(str(refs[n]) for n in outputs)],
                         input=feed, capture_output=True, text=True, env=env, check=True)
    seconds = time.perf_counter() - start
    got = np.array([[float(x) for x in line.split(",")] for line in run.stdout.split()])
    expected = np.column_stack([python_host[f"controller.{n}"] for n in outputs])
    relative = np.abs(got - expected) / np.maximum(np.abs(expected), 1e-300)
    print(f"C host: {len(got)} communication points in {seconds:.2f} s, largest relative difference "
          f"to the Python host {relative.max():.3g} (largest absolute {np.abs(got - expected).max():.3g})")
    shutil.rmtree(work, ignore_errors=True)


def status_layer_cost(stop=5.0, repeats=3):
    from ehsfmu.build import build_all

    work = Path(tempfile.mkdtemp())
    packages = {}
    for label, layer in (("with layer", True), ("pythonfmu binary", False)):
        build_all(ROOT, out=work / label.replace(" ", "_"), status_layer=layer)
        packages[label] = work / label.replace(" ", "_") / "ssp" / "EHSForceControl.ssp"
    times = {label: [] for label in packages}
    forces = {}
    for _ in range(repeats):
        for label, package in packages.items():
            start = time.perf_counter()
            forces[label] = simulate_ssp(package, "fig3", stop=stop)["plant.F"]
            times[label].append(time.perf_counter() - start)
    median = {label: float(np.median(t)) for label, t in times.items()}
    same = np.array_equal(forces["with layer"], forces["pythonfmu binary"])
    print(f"status layer: fig3 {stop:g} s, median of {repeats}: {median['with layer']:.2f} s with the layer, "
          f"{median['pythonfmu binary']:.2f} s with pythonfmu's binary alone, ratio "
          f"{median['with layer'] / median['pythonfmu binary']:.3f}; results identical: {same}")
    shutil.rmtree(work, ignore_errors=True)


def cross_check():
    from fmpy import simulate_fmu
    from fmpy.util import read_csv, validate_result

    for name in FMU_SCRIPTS:
        folder = ROOT / "fmus" / "cross-check" / name
        options = dict(line.split(", ") for line in (folder / f"{name}_ref.opt").read_text().splitlines())
        reference = read_csv(str(folder / f"{name}_ref.csv"))
        signals = read_csv(str(folder / f"{name}_in.csv")) if (folder / f"{name}_in.csv").exists() else None
        result = simulate_fmu(str(ROOT / "fmus" / f"{name}.fmu"), stop_time=float(options["StopTime"]),
                              output_interval=float(options["StepSize"]), input=signals,
                              output=list(reference.dtype.names[1:]))
        worst = max(np.abs(result[c] - reference[c]).max() for c in reference.dtype.names[1:])
        print(f"cross-check {name}: {len(result)} points, validate_result {validate_result(result, reference)}, "
              f"largest difference {worst:.3g}")


def schemas():
    import fmpy
    from lxml import etree

    folder = Path(fmpy.__file__).parent / "ssp" / "schema"
    ssd = etree.XMLSchema(etree.parse(str(folder / "SystemStructureDescription.xsd")))
    ssv = etree.XMLSchema(etree.parse(str(folder / "SystemStructureParameterValues.xsd")))
    documents = sorted((ROOT / "ssp").glob("*.ssd")) + sorted((ROOT / "ssp").glob("*/*.ssv"))
    valid = sum((ssd if p.suffix == ".ssd" else ssv).validate(etree.parse(str(p))) for p in documents)
    print(f"SSP 1.0 schemas: {valid} of {len(documents)} documents valid "
          f"({sum(p.suffix == '.ssd' for p in documents)} SSD, {sum(p.suffix == '.ssv' for p in documents)} SSV)")


if __name__ == "__main__":
    schemas()
    cross_check()
    c_host()
    status_layer_cost()
    libcosim_match()
