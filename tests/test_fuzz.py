"""The fuzz targets of the native harness (tests/fuzz): a short run of each, clean.

Each target is built with clang's libFuzzer, AddressSanitizer and UndefinedBehaviorSanitizer
and runs for 5 s (20 s at the full size, tests/sizes.py) from the corpus kept in the repository
(tests/fuzz/corpus, every input of which is replayed first: checked), with the reproducers of past
findings (tests/fuzz/regressions). Longer runs are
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

needs_clang = pytest.mark.skipif(find_tool("clang") is None,
                                 reason="clang is not installed: the fuzz targets need clang (libFuzzer)")


def _kept(target: str) -> list[Path]:
    return sorted(p for p in (FUZZ / "corpus" / target).glob("*") if p.is_file())


def test_the_corpus_of_every_target_is_kept_in_the_repository():
    """tests/fuzz/corpus/<target>: what earlier runs found (``run.py --update-corpus``), small inputs."""
    for target in TARGETS:
        inputs = _kept(target)
        assert len(inputs) >= 20, f"tests/fuzz/corpus/{target}: {len(inputs)} inputs"
        assert all(p.stat().st_size <= 512 for p in inputs)  # run.py's -max_len


@pytest.fixture(scope="module")
def fuzz_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    run = subprocess.run([sys.executable, str(FUZZ / "run.py"), "--seconds", str(SECONDS), "--build",
                          str(folder / "build"), "--artifacts", str(folder / "artifacts")],
                         capture_output=True, text=True, timeout=900)
    return run, folder


@needs_clang
def test_every_fuzz_target_runs_without_a_finding(fuzz_run):
    run, _ = fuzz_run
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]
    for target in TARGETS:
        line = next(line for line in run.stdout.splitlines() if line.startswith(f"{target}:"))
        executions, cov = re.search(r"(\d+) executions .*? cov (\d+)", line).groups()
        assert int(executions) > 1000 and int(cov) > 100, line
        # every kept input and reproducer was replayed first, and the replay alone covers most of what the run
        # reaches: a few seconds from the corpus add little to it (state: 643 -> 654 counters when the corpus
        # was kept); below 80 % the corpus no longer carries the long runs' findings (run.py --update-corpus)
        corpus, reproducers, replay_cov = map(int, re.search(
            r"replayed (\d+) corpus inputs and (\d+) reproducers, cov (\d+) after the replay", line).groups())
        assert corpus == len(_kept(target)) > 0, line
        assert reproducers == len(list((FUZZ / "regressions" / target).glob("*"))), line
        assert 0.8 * int(cov) <= replay_cov <= int(cov), line


@needs_clang
def test_the_reproducers_of_past_findings_pass(fuzz_run):
    """Each reproducer, run alone by its target binary, passes (it failed before its fix)."""
    _, folder = fuzz_run
    for reproducer in sorted((FUZZ / "regressions").glob("*/*")):
        binary = folder / "build" / f"fuzz_{reproducer.parent.name}"
        run = subprocess.run([str(binary), str(reproducer)], capture_output=True, text=True, timeout=60)
        assert run.returncode == 0, f"{reproducer.name}:\n{run.stderr[-3000:]}"
