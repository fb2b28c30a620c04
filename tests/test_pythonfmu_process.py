"""Tier 3: several pythonfmu FMUs loaded one after the other in one Python process.

A notebook user runs ``simulate_fmu`` on one FMU, then on another. Every FMU ships its
own copy of ``ehsfmu``; each ordered pair of the 7 FMUs must load and give, for both
FMUs, the very outputs each gives alone, each running the code it ships: through fmpy's ``simulate_fmu``, and through
``FMU2Slave`` with the first FMU freed (and its folder deleted, as fmpy does) or still
alive (stepped again after the second loaded).

A pair needs a process of its own (what is cached is per process), and pythonfmu's
instantiation is slow: the driver (``pythonfmu_driver.py``) imports fmpy once, and not
``ehsfmu``, as a notebook that loads FMUs only, then forks one child per run.
"""
from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS

pytestmark = pytest.mark.fmu

DRIVER = Path(__file__).with_name("pythonfmu_driver.py")
MODES = ("simulate_fmu", "freed", "alive")
PAIRS = list(itertools.permutations(FMU_SCRIPTS, 2))


def _drive(fmu_dir: Path, mode: str, runs: list[list[str]]) -> dict:
    """Run ``runs`` (lists of FMU names) in ``mode``, a fresh forked process each; their outputs by run."""
    environment = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    finished = subprocess.run([sys.executable, str(DRIVER), str(fmu_dir), mode, json.dumps(runs)],
                              capture_output=True, text=True, env=environment, timeout=900)
    assert finished.returncode == 0, finished.stderr[-3000:]
    return json.loads(finished.stdout.splitlines()[-1])


@pytest.mark.parametrize("mode", MODES)
def test_every_ordered_pair_loads_in_one_process_and_gives_each_fmus_own_outputs(built, mode):
    fmu_dir = built / "fmus"
    alone = _drive(fmu_dir, mode, [[name] for name in FMU_SCRIPTS])
    for name in FMU_SCRIPTS:
        assert "error" not in alone[name], (name, alone[name])
        assert alone[name][name]["own_code"], name
    paired = _drive(fmu_dir, mode, [list(pair) for pair in PAIRS])
    failures = {key: run["error"] for key, run in paired.items() if "error" in run}
    assert not failures, f"{len(failures)} of {len(PAIRS)} pairs failed in mode {mode}: {failures}"
    for first, second in PAIRS:
        run = paired[f"{first},{second}"]
        for name in (first, second):
            assert run[name]["own_code"], (mode, first, second, f"{name} runs code of another FMU")
            assert run[name]["rows"] == alone[name][name]["rows"], (mode, first, second, name)


def test_the_host_imports_its_own_ehsfmu_after_a_pythonfmu_fmu(built):
    """The FMU's copy of the package (models and adapter only) does not stand in for the installed one."""
    code = ("from fmpy import simulate_fmu; "
            f"simulate_fmu({str(built / 'fmus' / 'EHSPlant.fmu')!r}, stop_time=0.001, step_size=1e-4)" +
            "; import ehsfmu.cosim.master, ehsfmu.models.plant; "
            "print(ehsfmu.__file__); print(ehsfmu.models.plant.__file__, flush=True)")
    finished = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                              cwd=built)
    assert finished.returncode == 0, finished.stderr[-2000:]
    package = Path(__import__("ehsfmu").__file__).parent
    assert [Path(line) for line in finished.stdout.split()] == [package / "__init__.py",
                                                                 package / "models" / "plant.py"]


def test_release_leaves_an_ehsfmu_imported_from_elsewhere_alone(root):
    from ehsfmu.fmi.adapter import release_shipped_package

    loaded = sorted(name for name in sys.modules if name.startswith("ehsfmu"))
    assert release_shipped_package(str(root / "fmus" / "EHSPlant.py")) == []
    assert sorted(name for name in sys.modules if name.startswith("ehsfmu")) == loaded


def test_release_forgets_the_copy_beside_the_script(tmp_path):
    """In a process of its own: a copy of ``ehsfmu`` beside a script is forgotten, nothing else."""
    import shutil

    from ehsfmu.fmi.pythonfmu_edition import PACKAGE, runtime_files

    for file in runtime_files():
        target = tmp_path / "ehsfmu" / file.relative_to(PACKAGE)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(file, target)
    (tmp_path / "Script.py").write_text("import ehsfmu.models.plant\n"
                                        "from ehsfmu.fmi.adapter import release_shipped_package\n"
                                        "forgotten = release_shipped_package(__file__)\n")
    code = (f"import json, sys; sys.path.insert(0, {str(tmp_path)!r}); import Script; "
            "print(json.dumps([sorted(Script.forgotten), sorted(n for n in sys.modules if n.startswith('ehsfmu')), "
            f"{str(tmp_path)!r} in sys.path]))")  # sys.path is left as it was
    finished = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                              cwd=tmp_path.parent)
    assert finished.returncode == 0, finished.stderr[-2000:]
    forgotten, remaining, still_on_path = json.loads(finished.stdout)
    assert {"ehsfmu", "ehsfmu.fmi", "ehsfmu.fmi.adapter", "ehsfmu.models", "ehsfmu.models.plant"} <= set(forgotten)
    assert remaining == [] and still_on_path
