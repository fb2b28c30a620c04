"""The suite's skip policy (tests/conftest.py): with ``CI=true`` a skip not in tests/allowed_skips.txt fails the run,
and a native build that fails where a C compiler exists is an error of the tests, not a skip.

Each case of the policy runs pytest in a folder of its own with a copy of the suite's conftest.py, an
allowed-skips file of the case and a few tests that skip; the exit status and the report are
checked, on one process and on xdist workers (the controller sees the workers' skips).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ALLOWED_SKIPS, BuildFailed, build_for_tests, read_allowed_skips
from ehsfmu.fmi import native_edition

HERE = Path(__file__).resolve().parent

DEMO = '''
import pytest

def test_passes():
    assert True

def test_allowed():
    pytest.skip("the allowed reason, with details")

@pytest.mark.skipif(True, reason="the allowed marker reason")
def test_allowed_by_marker():
    pass
'''

SURPRISE = '''
import pytest

@pytest.fixture
def needs_a_tool():
    pytest.skip("a tool is missing")

def test_surprise(needs_a_tool):
    pass
'''

MODULE = '''
import pytest
pytest.skip("the whole module is skipped", allow_module_level=True)

def test_never():
    pass
'''

ALLOWED = """# a comment
tests/test_demo.py::test_allowed | the allowed reason | the case's allowed skip
tests/test_demo.py::test_allowed_by_* | the allowed marker reason | a pattern
"""


def _project(tmp_path: Path, files: dict[str, str], allowed: str = ALLOWED) -> Path:
    folder = tmp_path / "project"
    (folder / "tests").mkdir(parents=True)
    shutil.copy(HERE / "conftest.py", folder / "tests" / "conftest.py")
    (folder / "tests" / "allowed_skips.txt").write_text(allowed)
    for name, text in files.items():
        (folder / "tests" / name).write_text(text)
    return folder


def _pytest(folder: Path, ci: str | None, *options: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "PYTEST_ADDOPTS", "PYTEST_XDIST_WORKER")}
    env["PYTEST_DISABLE_PLUGIN_AUTOLOAD"] = "1"  # no dash or hypothesis plugin: a second instead of five
    if ci is not None:
        env["CI"] = ci
    return subprocess.run([sys.executable, "-m", "pytest", "-rs", "-p", "no:cacheprovider", *options, "tests"],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=300)


def test_allowed_skips_pass_in_ci(tmp_path):
    run = _pytest(_project(tmp_path, {"test_demo.py": DEMO}), "true")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "1 passed, 2 skipped" in run.stdout and "UNEXPECTED" not in run.stdout
    assert "SKIPPED [1] tests/test_demo.py" in run.stdout  # -rs: each skip with its reason
    assert "every skip is in" in run.stdout


@pytest.mark.parametrize("workers", [None, "2"], ids=["one process", "xdist"])
def test_a_skip_not_on_the_list_fails_a_ci_run(tmp_path, workers):
    folder = _project(tmp_path, {"test_demo.py": DEMO, "test_surprise.py": SURPRISE, "test_module.py": MODULE})
    options = () if workers is None else ("-p", "xdist", "-n", workers)
    run = _pytest(folder, "true", *options)
    assert run.returncode == 1, run.stdout + run.stderr
    unexpected = re.findall(r"UNEXPECTED SKIP (\S+): (.*)", run.stdout)
    assert sorted(unexpected) == [("tests/test_module.py", "the whole module is skipped"),
                                  ("tests/test_surprise.py::test_surprise", "a tool is missing")], run.stdout
    assert "2 skip(s) not in tests/allowed_skips.txt: the run fails" in run.stdout


def test_outside_ci_a_skip_is_only_reported(tmp_path):
    folder = _project(tmp_path, {"test_demo.py": DEMO, "test_surprise.py": SURPRISE})
    for ci in (None, "false", ""):
        run = _pytest(folder, ci)
        assert run.returncode == 0, run.stdout + run.stderr
        assert "SKIPPED [1] tests/test_surprise.py" in run.stdout and "UNEXPECTED" not in run.stdout


def test_an_allowed_test_skipping_for_another_reason_fails_a_ci_run(tmp_path):
    other = DEMO.replace('pytest.skip("the allowed reason, with details")', 'pytest.skip("something else")')
    run = _pytest(_project(tmp_path, {"test_demo.py": other}), "true")
    assert run.returncode == 1, run.stdout + run.stderr
    assert re.findall(r"UNEXPECTED SKIP (\S+): (.*)", run.stdout) == [("tests/test_demo.py::test_allowed",
                                                                       "something else")]


def test_a_failing_run_keeps_its_own_status(tmp_path):
    failing = SURPRISE + "\n\ndef test_fails():\n    assert False\n"
    run = _pytest(_project(tmp_path, {"test_surprise.py": failing}), "true")
    assert run.returncode == 1 and "1 failed" in run.stdout and "UNEXPECTED SKIP" in run.stdout


def test_a_malformed_entry_is_an_error(tmp_path):
    run = _pytest(_project(tmp_path, {"test_demo.py": DEMO}, ALLOWED + "tests/test_demo.py::test_x | no reason\n"),
                  "true")
    assert run.returncode != 0 and "allowed_skips.txt:4: expected" in run.stdout + run.stderr


def test_every_allowed_skip_names_a_test_of_the_suite_and_its_reason():
    """Each entry's pattern names test functions that exist, and the reason is the text of a skip in that file."""
    entries = read_allowed_skips(ALLOWED_SKIPS)
    assert entries, "the list may be empty, but then this test and the file go together"
    for entry in entries:
        path, _, function = entry.pattern.partition("::")
        source = (HERE.parent / path).read_text()
        names = re.findall(r"^def (test_\w+)", source, flags=re.M)
        assert any(re.fullmatch(function.replace("*", r"\w*").split("[")[0], name) for name in names), entry
        assert entry.reason in source, entry
        assert len(entry.why) > 40, entry  # an argued reason, not a word


def test_the_ci_script_sets_ci_and_runs_the_readmes_test_command(root):
    script = (root / ".ci" / "run").read_text()
    readme = (root / "README.md").read_text()
    command = re.search(r"Tests .*?```sh\n(.*?)\n```", readme, flags=re.S).group(1)
    assert command.endswith("python -m pytest -q") and command in script
    assert re.search(r"^export CI=true$", script, flags=re.M)
    assert script.index("export CI=true") < script.index(command)


@pytest.mark.skipif(native_edition.find_compiler() is None, reason="no C compiler")
def test_a_native_build_that_fails_with_a_compiler_is_an_error_of_the_tests_not_a_skip(monkeypatch, tmp_path):
    """The tests' build (the ``built`` fixture) of native sources with an ``#error``: the build's own
    NativeBuildError with the compiler's message (no edition quietly left out, nothing skipped)."""
    native = tmp_path / "native"
    shutil.copytree(native_edition.NATIVE_DIR, native)
    broken = native / "harness" / "fmi2.c"
    broken.write_text(broken.read_text() + "\n#error native harness broken on purpose\n")
    monkeypatch.setattr(native_edition, "NATIVE_DIR", native)
    with pytest.raises((native_edition.NativeBuildError, BuildFailed), match="native harness broken on purpose") as raised:
        build_for_tests(tmp_path / "out")
    assert str(broken) in str(raised.value)
    assert not (tmp_path / "out" / "ssp" / "native").exists()
