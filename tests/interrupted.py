"""A sweep interrupted with Ctrl-C after its first run, as from a terminal (a pseudo-terminal here).

Shared by the tests of the CSV and the Parquet sweep output: the progress bar runs on the terminal,
and SIGINT reaches the sweep as a user's Ctrl-C does.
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
