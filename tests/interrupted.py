"""Runs interrupted with Ctrl-C: a sweep after its first run, as from a terminal (a pseudo-terminal
here), and a long simulate once its output has grown.

Shared by the tests of the CSV and the Parquet output: the progress bar runs on the terminal, and
SIGINT reaches the command as a user's Ctrl-C does.
"""
from __future__ import annotations

import os
import pty
import signal
import subprocess
import sys
import time

GAMMAS = "controller.Gamma=300,400,500,600,700,800,900,1000"


def interrupted_sweep(ssp, output) -> tuple[int, str]:
    """Run ``ehsfmu sweep`` of 8 long runs into ``output``, Ctrl-C after the first: (exit status, terminal text)."""
    controller, terminal = pty.openpty()
    process = subprocess.Popen([sys.executable, "-m", "ehsfmu.cli", "sweep", str(ssp), "--scenario", "fig3",
                                "--grid", GAMMAS, "--stop", "100", "--workers", "1", "--output", str(output)],
                               stdout=subprocess.PIPE, stderr=terminal, text=True,
                               # as from a terminal: a background job inherits SIGINT ignored
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.close(terminal)
    seen = ""
    deadline = time.monotonic() + 300
    while "1/8" not in seen and time.monotonic() < deadline:
        seen += os.read(controller, 1024).decode(errors="replace")
    process.send_signal(signal.SIGINT)
    process.communicate(timeout=120)
    try:
        while chunk := os.read(controller, 1024):
            seen += chunk.decode(errors="replace")
    except OSError:  # the terminal closed with the process
        pass
    os.close(controller)
    return process.returncode, seen


def interrupted_simulate(ssp, output) -> tuple[int, str]:
    """Run a 1000 s ``ehsfmu simulate`` of fig3 into ``output``, Ctrl-C once it holds 2 MB: (exit status, stderr)."""
    process = subprocess.Popen([sys.executable, "-m", "ehsfmu.cli", "simulate", str(ssp), "--scenario", "fig3",
                                "--stop", "1000", "--output", str(output)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while (not output.exists() or output.stat().st_size < 2_000_000) and time.monotonic() < deadline:
        time.sleep(0.1)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    return process.returncode, stderr
