"""The tuning page's listening address, read from the kernel's socket table, not from the URL it prints.

docs/tuning-page.md: "The server binds 127.0.0.1 (this machine only; ``--host`` to serve others)
and prints its URL". Here the server's own listening sockets (those whose inodes are among its
open files) are looked up in /proc/net/tcp and tcp6: by default exactly one, on 127.0.0.1 and
the port asked for, and nothing on another address; ``--host`` moves it (to another loopback
address here, so no other machine is ever served by a test).
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("dash", reason="the tuning page needs the [app] extra (dash)")

pytestmark = pytest.mark.fmu

LISTEN = "0A"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _address(hex_address: str, family: str) -> str:
    raw = bytes.fromhex(hex_address)
    if family == "tcp":
        return socket.inet_ntop(socket.AF_INET, raw[::-1])
    return socket.inet_ntop(socket.AF_INET6, b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4)))


def listening_sockets(pid: int) -> set[tuple[str, int]]:
    """(address, port) of every TCP socket process ``pid`` listens on (IPv4 and IPv6), from /proc."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    found = set()
    for family in ("tcp", "tcp6"):
        table = Path(f"/proc/{pid}/net/{family}")
        if not table.exists():
            continue
        for line in table.read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state == LISTEN and inode in inodes:
                address, port = local.split(":")
                found.add((_address(address, family), int(port, 16)))
    return found


def _get(url: str) -> int:
    with urllib.request.urlopen(url, timeout=10) as response:
        return response.status


@pytest.fixture
def serve(native_ssp):
    processes = []

    def start(*options):
        port = _free_port()
        process = subprocess.Popen([sys.executable, "-m", "ehsfmu.cli", "app", str(native_ssp), "--port", str(port),
                                    *options], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        processes.append(process)
        line = process.stdout.readline()  # printed once it listens
        deadline = time.monotonic() + 60
        while not listening_sockets(process.pid) and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.1)
        return process, port, line

    yield start
    for process in processes:
        process.terminate()
        process.wait(timeout=20)


def test_by_default_the_page_listens_on_loopback_only(serve):
    process, port, line = serve()
    assert listening_sockets(process.pid) == {("127.0.0.1", port)}, line
    assert f"http://127.0.0.1:{port}/" in line
    assert _get(f"http://127.0.0.1:{port}/") == 200


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="127.0.0.2 is a loopback address on Linux")
def test_host_binds_the_address_asked_for_and_no_other(serve):
    process, port, line = serve("--host", "127.0.0.2")
    assert listening_sockets(process.pid) == {("127.0.0.2", port)}, line
    assert _get(f"http://127.0.0.2:{port}/") == 200
    with pytest.raises(urllib.error.URLError):  # the default address is not served as well
        _get(f"http://127.0.0.1:{port}/")
