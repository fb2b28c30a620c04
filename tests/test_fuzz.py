"""The fuzz targets of the native harness (tests/fuzz): a short run of each, clean.

Each target is built with clang's libFuzzer, AddressSanitizer and UndefinedBehaviorSanitizer
and runs for 5 s (20 s at the full size, tests/sizes.py) from the corpus kept in the repository,
after the reproducers of past findings (tests/fuzz/regressions). Longer runs are
``tests/fuzz/run.py --seconds N`` (the corpus replay, which covers what earlier long runs found, is
the first part of every run). A sanitizer report, a failed check of the target or a timeout fails
the test with the finding's log.
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

FUZZ = Path(__file__).resolve().parent / "fuzz"
sys.path.insert(0, str(FUZZ))
from run import TARGETS, find_tool  # noqa: E402
from sizes import sized  # noqa: E402

#: Seconds of each target in the suite.
SECONDS = sized(5, 20)

pytestmark = pytest.mark.skipif(find_tool("clang") is None,
                                reason="clang is not installed: the fuzz targets need clang (libFuzzer)")


@pytest.fixture(scope="module")
def fuzz_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    run = subprocess.run([sys.executable, str(FUZZ / "run.py"), "--seconds", str(SECONDS), "--build",
                          str(folder / "build"), "--artifacts", str(folder / "artifacts")],
                         capture_output=True, text=True, timeout=900)
    return run, folder


def test_every_fuzz_target_runs_without_a_finding(fuzz_run):
    run, _ = fuzz_run
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]
    for target in TARGETS:
        line = next(line for line in run.stdout.splitlines() if line.startswith(f"{target}:"))
        executions, cov = re.search(r"(\d+) executions .* cov (\d+)", line).groups()
        assert int(executions) > 1000 and int(cov) > 100, line


def test_the_reproducers_of_past_findings_pass(fuzz_run):
    """Each reproducer, run alone by its target binary, passes (it failed before its fix)."""
    _, folder = fuzz_run
    for reproducer in sorted((FUZZ / "regressions").glob("*/*")):
        binary = folder / "build" / f"fuzz_{reproducer.parent.name}"
        run = subprocess.run([str(binary), str(reproducer)], capture_output=True, text=True, timeout=60)
        assert run.returncode == 0, f"{reproducer.name}:\n{run.stderr[-3000:]}"
