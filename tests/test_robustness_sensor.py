"""``ehsfmu robustness --sensor``: the named sensor in every Monte-Carlo draw, against the PI tuned for it, the
draws that chatter counted (a sample at the valve's limit after 2 s, carried by the sweep's rows)."""
from __future__ import annotations

import re
import subprocess
import sys

import pytest

from ehsfmu.studies.baselines import tuned_pi

pytestmark = pytest.mark.fmu


def _robustness(*args):
    return subprocess.run([sys.executable, "-m", "ehsfmu.cli", "robustness", *map(str, args)], capture_output=True,
                          text=True)


def test_an_unknown_sensor_or_one_without_a_tuned_pi_at_the_step_is_one_line_and_exit_2(native_ssp, tmp_path):
    for sensor, says in (("nope", "known are ideal, loadcell"), ("adc16", "gains tuned at h = 0.0002 s: tuned at")):
        run = _robustness("--ssp-dir", native_ssp.parent, "--sensor", sensor, "--step", "2e-4", "--output", tmp_path)
        assert run.returncode == 2 and run.stderr.count("\n") == 1 and says in run.stderr, run.stderr
        assert not list(tmp_path.iterdir())  # nothing written


def test_the_draws_carry_the_sensor_and_the_pi_tuned_for_it(native_ssp, tmp_path):
    run = _robustness("--ssp-dir", native_ssp.parent, "--sensor", "noisy", "--step", "1e-3", "--stop", "4",
                      "--draws", "2", "--no-hf", "--no-nominal", "--quiet", "--output", tmp_path)
    assert run.returncode == 0, run.stderr
    text = (tmp_path / "robustness.md").read_text()
    assert "sensor (Monte-Carlo draws) = noisy" in text
    assert str(tuned_pi(1e-3, "noisy")) in text
    rows = {m.group(1): m.group(2).split(" | ") for m in re.finditer(r"^\| (PI tuned|HOSMC) \| (.*) \|$", text, re.M)}
    assert rows["PI tuned"][0] == "2"
    chatters = rows["PI tuned"][7]
    assert chatters.isdigit()  # counted from the rows' share at the limit, not "–"
