"""The platforms the native FMUs are built for, and the C compiler that builds each.

Every native FMU carries one shared library per platform, compiled from the same C
sources with the same strict flags (:data:`ehsfmu.fmi.native_edition.CFLAGS`):

========================  ==================  ==================  =========================
platform                  FMI 2.0 folder      FMI 3.0 folder      compiler (Debian package)
========================  ==================  ==================  =========================
x86-64 Linux (the host)   ``linux64``         ``x86_64-linux``    ``$CC``, ``cc`` or ``gcc``
x86-64 Windows            ``win64``           ``x86_64-windows``  ``x86_64-w64-mingw32-gcc``
                                                                  (gcc-mingw-w64-x86-64)
aarch64 Linux             ``aarch64-linux``   ``aarch64-linux``   ``aarch64-linux-gnu-gcc``
                                                                  (gcc-aarch64-linux-gnu)
========================  ==================  ==================  =========================

FMI 2.0 names no folder for 64-bit ARM (its names are win32/win64, linux32/linux64,
darwin32/darwin64), and ``linux64`` is taken by the x86-64 library, so the aarch64
library of an FMI 2.0 FMU sits in the folder FMI 3.0 names for the platform,
``aarch64-linux``. fmpy 0.3.32 on an aarch64 machine reads FMI 2.0 binaries from
``linux64``: :func:`library_path` gives the file to pass as its ``libraryPath``.

The Windows library links the C runtime Windows has (msvcrt.dll) and libgcc
statically (``-static-libgcc``), so it needs only KERNEL32.dll and msvcrt.dll; it
exports only the FMI functions (they are the only ``__declspec(dllexport)`` symbols).
On ELF platforms ``-fvisibility=hidden`` leaves only the FMI functions in the dynamic
symbol table.
"""
from __future__ import annotations

import os
import platform as _platform
import shutil
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Toolchain", "TOOLCHAINS", "HOST", "host_toolchain", "available_toolchains", "library_path",
           "host_platform"]


@dataclass(frozen=True)
class Toolchain:
    """One target platform of the native FMUs and how to compile for it.

    Attributes
    ----------
    name : str
        The FMI 3.0 platform tuple (``x86_64-windows``), the platform's name in the project.
    fmi2_folder, fmi3_folder : str
        The folder under ``binaries/`` of an FMI 2.0 and of an FMI 3.0 FMU.
    compiler : str
        The cross compiler's command (empty for the host platform: ``$CC``, ``cc`` or ``gcc``).
    package : str
        The Debian package that provides it (named in the warning when it is missing).
    extension : str
        The shared library's file suffix.
    link_flags : tuple of str
        Flags the platform's link needs: for Windows a static libgcc (no MinGW DLL on the
        user's machine) and no symbol table (MinGW's static start-up objects bring debug
        sections that would triple the DLL's size; the exports stay).
    runner : tuple of str
        The command prefix that runs a program of this platform on an x86-64 Linux machine
        (Wine, qemu-user), for the tests.
    """

    name: str
    fmi2_folder: str
    fmi3_folder: str
    compiler: str
    package: str
    extension: str
    link_flags: tuple = ()
    runner: tuple = ()

    def folder(self, fmi_version: int) -> str:
        """The folder under ``binaries/`` for FMI ``fmi_version``."""
        return self.fmi2_folder if fmi_version == 2 else self.fmi3_folder

    def find(self) -> str | None:
        """The compiler's path on this machine, or None if it is not installed."""
        if not self.compiler:
            return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
        return shutil.which(self.compiler)


#: The platform of the build machine (x86-64 Linux): the system compiler.
HOST = Toolchain("x86_64-linux", "linux64", "x86_64-linux", "", "gcc", ".so")
#: Every platform the native FMUs carry, the host's first.
TOOLCHAINS = (
    HOST,
    Toolchain("x86_64-windows", "win64", "x86_64-windows", "x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64",
              ".dll", ("-static-libgcc", "-s"), ("wine",)),
    Toolchain("aarch64-linux", "aarch64-linux", "aarch64-linux", "aarch64-linux-gnu-gcc", "gcc-aarch64-linux-gnu",
              ".so", (), ("qemu-aarch64", "-L", "/usr/aarch64-linux-gnu")),
)


def host_toolchain() -> Toolchain:
    """The toolchain of the build machine's own platform."""
    return HOST


def available_toolchains(toolchains=TOOLCHAINS) -> tuple[list[Toolchain], list[Toolchain]]:
    """``(found, missing)``: the toolchains whose compiler is installed, and the others."""
    found = [t for t in toolchains if t.find()]
    return found, [t for t in toolchains if t not in found]


def host_platform() -> str:
    """This machine's FMI 3.0 platform tuple (``x86_64-linux``, ``aarch64-darwin``, ...)."""
    machine = _platform.machine().lower()
    architecture = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64"}.get(machine,
                                                                                                       machine)
    system = {"Windows": "windows", "Darwin": "darwin"}.get(_platform.system(), "linux")
    return f"{architecture}-{system}"


def library_path(unzipped: Path, model_identifier: str, fmi_version: int, platform: str | None = None) -> Path:
    """The shared library of an extracted native FMU for ``platform`` (default: this machine's).

    For an FMI 2.0 FMU on aarch64 Linux this is ``binaries/aarch64-linux/<id>.so``, the file
    to give fmpy as ``FMU2Slave(..., libraryPath=...)`` there.

    Raises
    ------
    ValueError
        If the FMUs carry no library for that platform.
    """
    platform = platform or host_platform()
    for toolchain in TOOLCHAINS:
        if toolchain.name == platform:
            return Path(unzipped) / "binaries" / toolchain.folder(fmi_version) / (model_identifier + toolchain.extension)
    shipped = ", ".join(t.name for t in TOOLCHAINS)
    raise ValueError(f"no binary for platform {platform!r} (the FMUs carry {shipped}): "
                     "build one from the FMU's sources/ (see sources/README.txt)")
