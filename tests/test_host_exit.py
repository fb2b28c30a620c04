"""Tier 3: hosts that ran a pythonfmu FMU exit normally, without an abort.

pythonfmu 0.7.0's binary releases its interpreter state twice at exit, the second time in
memory the first had freed; exit() runs the two in the order that corrupts the heap
(``fmi2_status_layer.c``, point 4, has the mechanism and the fix). The abort it caused
("free(): corrupted unsorted chunks", exit status 134) showed in the FMUs whose models
import numpy (HOSMCController, PIOBCController) in every run of a C host that returns from
main; in the other five the same write went unnoticed, which only valgrind shows.

- a C host (``c_host/exit_host.c``) that returns from main, with and without ``dlclose``,
  runs every pythonfmu FMU again and again, each run a fresh process;
- a Python host runs ``fmpy.simulate_fmu`` and ends as any script ends;
- at full size (``EHSFMU_TEST_SIZE=full``; collected then only), the C host on an FMU without
  numpy and the Python host under valgrind: no access to freed memory from pythonfmu's binary or
  the layer.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from sizes import FULL, sized

from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS, STATUS_LAYER_INNER

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the status layer "
                                                  "is the Linux binary of the pythonfmu FMUs")]

#: Runs of the C host per FMU and per way of ending (the numpy FMUs aborted in every run).
C_RUNS = sized(3, 50)
#: Runs of the Python host per FMU.
PYTHON_RUNS = sized(2, 10)
ROOT = Path(__file__).resolve().parents[1]


def _host_environment() -> dict[str, str]:
    """The environment of a host that knows nothing of Python: the status layer finds its runtime itself."""
    return {k: v for k, v in os.environ.items()
            if not k.startswith("PYTHON") and k not in ("LD_PRELOAD", "VIRTUAL_ENV")}


@pytest.fixture(scope="module")
def exit_host(tmp_path_factory) -> Path:
    import fmpy

    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler: no status layer and no C host")
    program = tmp_path_factory.mktemp("exit_host") / "exit_host"
    subprocess.run([compiler, "-O1", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-o", str(program),
                    str(ROOT / "tests" / "c_host" / "exit_host.c"), "-ldl"], check=True)
    return program


@pytest.fixture(scope="module")
def unzipped(built, tmp_path_factory):
    """``unzipped(name)``: (library, GUID, resource URI) of the pythonfmu FMU ``name``, extracted once."""
    from fmpy import extract, read_model_description

    folder, known = tmp_path_factory.mktemp("exit_fmus"), {}

    def get(name: str):
        if name not in known:
            fmu = built / "fmus" / f"{name}.fmu"
            target = Path(extract(str(fmu), unzipdir=str(folder / name)))
            library = target / "binaries" / "linux64" / f"{name}.so"
            assert (library.parent / STATUS_LAYER_INNER).is_file(), "the FMU's binary must be the status layer"
            known[name] = (library, read_model_description(str(fmu)).guid, (target / "resources").as_uri())
        return known[name]

    return get


@pytest.mark.parametrize("unload", [False, True], ids=["return", "dlclose-return"])
@pytest.mark.parametrize("name", FMU_SCRIPTS)
def test_a_c_host_that_returns_from_main_exits_cleanly_every_time(exit_host, unzipped, name, unload):
    library, guid, resources = unzipped(name)
    command = [str(exit_host), str(C_RUNS), str(library), guid, resources] + (["dlclose"] if unload else [])
    run = subprocess.run(command, capture_output=True, text=True, env=_host_environment(), timeout=60 + 10 * C_RUNS)
    assert run.stdout.splitlines()[-1:] == [f"runs {C_RUNS} clean {C_RUNS}"], run.stdout + run.stderr[-3000:]
    assert run.returncode == 0
    assert "corrupted" not in run.stderr and "free()" not in run.stderr, run.stderr[-3000:]


def test_the_c_host_reports_a_run_that_aborts(exit_host, tmp_path):
    """The host's own check: a library that aborts in its destructor is a run that is not clean."""
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    source = tmp_path / "aborts.c"
    # the calls go through pointers of the FMI types: on x86-64 and aarch64 extra arguments are ignored
    source.write_text("#include <stdlib.h>\n"
                      "static int dummy;\n"
                      "__attribute__((destructor)) static void at_exit(void) { abort(); }\n"
                      "void *fmi2Instantiate(void) { return &dummy; }\n"
                      "void fmi2FreeInstance(void) {}\n"
                      + "".join(f"int {name}(void) {{ return 0; }}\n"
                                for name in ("fmi2SetupExperiment", "fmi2EnterInitializationMode",
                                             "fmi2ExitInitializationMode", "fmi2DoStep", "fmi2Terminate")))
    library = tmp_path / "aborts.so"
    subprocess.run([compiler, "-shared", "-fPIC", "-o", str(library), str(source)], check=True, capture_output=True)
    run = subprocess.run([str(exit_host), "2", str(library), "guid", "file:///"], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 1
    assert run.stdout.splitlines() == ["run 1: signal 6 (Aborted)", "run 2: signal 6 (Aborted)", "runs 2 clean 0"]


PYTHON_HOST = """
import sys
from fmpy import simulate_fmu
result = simulate_fmu(sys.argv[1], stop_time=0.002, output_interval=1e-4)
print("rows", len(result))
"""


@pytest.mark.parametrize("name", FMU_SCRIPTS)
def test_a_python_host_exits_normally_after_simulate_fmu(built, name):
    """fmpy's simulate_fmu, then the end of the script: the interpreter's own exit, no os._exit."""
    fmu = str(built / "fmus" / f"{name}.fmu")
    for _ in range(PYTHON_RUNS):
        run = subprocess.run([sys.executable, "-c", PYTHON_HOST, fmu], capture_output=True, text=True, timeout=120)
        assert (run.returncode, run.stdout.split()) == (0, ["rows", "21"]), run.stderr[-3000:]


# --- valgrind: the write into freed memory itself, in every FMU ------------------------------

def _freed_accesses(report: str, library_names: tuple[str, ...]) -> list[str]:
    """The error records of a valgrind report that touch freed memory or come from ``library_names``."""
    records = re.split(r"\n==\d+== \n", report)
    return [record for record in records if re.search(r"==\d+== (Invalid|Conditional|Use of|Syscall)", record)
            and ("free'd" in record or any(name in record for name in library_names))]


def test_freed_accesses_finds_what_valgrind_reported_before_the_fix():
    """The filter of the two valgrind tests, on the report of the defect they guard against."""
    before = ("==1== Invalid read of size 4\n==1==    at 0x5770865: finalizePythonInterpreter (in /x/"
              "pythonfmu-export.so)\n==1==    by 0x4001129: _dl_call_fini (dl-call_fini.c:43)\n==1==  Address "
              "0x4c03818 is 8 bytes inside a block of size 128 free'd\n==1== \n==1== Invalid read of size 8\n"
              "==1==    at 0x4023C6C: strncmp (strcmp-sse2.S:160)\n==1==  Address 0x658c3c1 is 1 bytes inside a "
              "block of size 8 alloc'd\n==1== \n")
    found = _freed_accesses(before, ("pythonfmu-export.so",))
    assert len(found) == 1 and "finalizePythonInterpreter" in found[0]


def _valgrind() -> str:
    if shutil.which("valgrind") is None:
        pytest.skip("needs valgrind")
    return shutil.which("valgrind")


if FULL:  # about 40 s under valgrind: collected at full size only (tests/sizes.py), so no skip in the default run
    def test_under_valgrind_a_c_host_touches_no_freed_memory_at_exit(exit_host, unzipped):
        """EHSPlant imports no numpy: its exit never aborted, but wrote into freed memory all the same."""
        valgrind = _valgrind()
        library, guid, resources = unzipped("EHSPlant")
        run = subprocess.run([valgrind, "--num-callers=30", str(exit_host), "0", str(library), guid, resources],
                             capture_output=True, text=True, env=_host_environment(), timeout=600)
        assert run.returncode == 0, run.stderr[-3000:]
        assert "ERROR SUMMARY" in run.stderr
        assert _freed_accesses(run.stderr, (STATUS_LAYER_INNER, library.name)) == []

    def test_under_valgrind_a_python_host_touches_no_freed_memory_at_exit(built):
        valgrind = _valgrind()
        fmu = str(built / "fmus" / "HOSMCController.fmu")
        run = subprocess.run([valgrind, "--num-callers=30", sys.executable, "-c", PYTHON_HOST, fmu],
                             capture_output=True, text=True, timeout=900)
        assert run.returncode == 0 and "rows 21" in run.stdout, run.stderr[-3000:]
        assert _freed_accesses(run.stderr, (STATUS_LAYER_INNER, "HOSMCController.so")) == []
