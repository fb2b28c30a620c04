"""The pythonfmu edition: build the FMUs with pythonfmu and complete their model descriptions.

pythonfmu 0.7.0 writes neither units nor output dependencies. After the build the
model description is completed here: a ``UnitDefinitions`` element with the SI
base-unit exponents of every unit used, ``unit=`` on every real variable (from the
parameter dataclasses and the adapters' signal tables), and the model structure
(:func:`~ehsfmu.fmi.model_description.complete_model_description`): no output of these
FMUs depends directly on an input, they are all computed in ``doStep`` and in
initialization mode (outputs ``initial="calculated"``, each an ``InitialUnknown``).

On Linux the FMU's binary is then the project's FMI status layer
(``native/fmi2_status_layer.c``, compiled here with the system C compiler), with
pythonfmu's binary beside it as ``pythonfmu-export.so``: the layer returns fmi2Error,
fmi2Warning or fmi2Discard when the slave logs at that level, and loads the Python
runtime itself in hosts that have none. Without a C compiler the FMUs keep
pythonfmu's binary (a warning says so; errors then only appear in the log).
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
import zipfile
from pathlib import Path

from .model_description import SI_UNITS, complete_model_description

__all__ = ["FMU_SCRIPTS", "runtime_files", "build_fmu", "repack", "compile_status_layer", "STATUS_LAYER_INNER"]

#: File name of pythonfmu's binary inside an FMU whose binary is the status layer.
STATUS_LAYER_INNER = "pythonfmu-export.so"

#: The FMUs of the project, by adapter script in fmus/.
FMU_SCRIPTS = ("EHSPlant", "EHSPlantHF", "HOSMCController", "PIOBCController", "PIController", "ForceReference",
               "DisturbanceSource", "LoadCell")

#: The package's own files that travel inside every pythonfmu FMU: the pure models and the
#: adapter helpers (the package ``__init__`` files import nothing else).
PACKAGE = Path(__file__).resolve().parents[1]


def runtime_files() -> list[Path]:
    """The files of ``ehsfmu`` that run inside the FMUs: ``models/``, ``fmi/adapter.py``, the ``__init__``s."""
    files = [PACKAGE / "__init__.py", PACKAGE / "fmi" / "__init__.py", PACKAGE / "fmi" / "adapter.py"]
    return files + sorted((PACKAGE / "models").glob("*.py"))


def _load_units(script: Path) -> dict[str, str]:
    spec = importlib.util.spec_from_file_location(f"_units_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    slave = getattr(module, script.stem)(instance_name="units")
    return slave.variables.units


def _libpython() -> tuple[str, str]:
    """Path and soname of this interpreter's shared Python runtime (the layer's choice in a C host)."""
    soname = sysconfig.get_config_var("INSTSONAME") or f"libpython{sysconfig.get_python_version()}.so.1.0"
    path = Path(sysconfig.get_config_var("LIBDIR") or "") / soname
    return (str(path) if path.is_file() else soname), soname


def compile_status_layer(dest: Path, libpython: str | None = None, python: str | None = None) -> Path | None:
    """Compile the FMI status layer into ``dest``; None (with a warning) where that is impossible.

    The layer records a libpython and an interpreter, by default this interpreter's,
    so that a host without Python runs the FMU in this environment (its numpy).
    """
    if not sys.platform.startswith("linux"):
        return None
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        warnings.warn("no C compiler (cc, gcc or $CC): the FMUs keep pythonfmu's binary, which reports "
                      "errors in the log only (fmi2OK/fmi2Discard instead of fmi2Error)", stacklevel=2)
        return None
    import fmpy

    source = Path(__file__).resolve().parent / "native" / "fmi2_status_layer.c"
    target = Path(dest) / "fmi2_status_layer.so"
    own_libpython, soname = _libpython()
    libpython = own_libpython if libpython is None else libpython
    python = sys.executable if python is None else python

    def quoted(text: str) -> str:
        return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'

    command = [compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror",
               f"-I{Path(fmpy.__file__).parent / 'c-code'}",
               f"-DEHSFMU_LIBPYTHON={quoted(libpython)}", f"-DEHSFMU_LIBPYTHON_SONAME={quoted(soname)}",
               f"-DEHSFMU_PYTHON={quoted(python)}",
               str(source), "-o", str(target), "-ldl", "-lpthread"]
    try:
        run = subprocess.run(command, capture_output=True, text=True)
        failure = run.stderr.strip() if run.returncode != 0 else None
    except OSError as error:
        failure = str(error)
    if failure is not None:
        warnings.warn(f"the FMI status layer did not compile ({compiler}): the FMUs keep pythonfmu's binary. "
                      f"{failure}", stacklevel=2)
        return None
    return target


def build_fmu(script: Path, dest: Path, status_layer: Path | None = None) -> Path:
    """Build one FMU from an adapter script, embedding the ``ehsfmu`` package.

    With ``status_layer`` (from :func:`compile_status_layer`) the layer becomes the
    FMU's linux64 binary and pythonfmu's binary moves beside it.
    """
    from pythonfmu import FmuBuilder

    with tempfile.TemporaryDirectory(prefix="ehsfmu_build_") as tmp:
        staged = Path(tmp) / "ehsfmu"
        for file in runtime_files():
            target = staged / file.relative_to(PACKAGE)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(file, target)
        built = FmuBuilder.build_FMU(script, dest=Path(tmp), project_files=[staged],
                                     needsExecutionTool=False, canGetAndSetFMUstate=True)
        units = _load_units(script)
        return repack(built, dest / built.name, status_layer, lambda data: complete_model_description(data, units))


def repack(built: Path, target: Path, status_layer: Path | None = None, description=None) -> Path:
    """Copy the pythonfmu FMU ``built`` to ``target``, with ``status_layer`` as its linux64 binary.

    pythonfmu's binary then moves beside the layer as :data:`STATUS_LAYER_INNER`;
    ``description(bytes) -> bytes``, if given, rewrites ``modelDescription.xml``.
    """
    binary = f"binaries/linux64/{Path(built).stem}.so"
    with zipfile.ZipFile(built) as source, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as out:
        for item in source.infolist():
            data = source.read(item.filename)
            if description is not None and item.filename == "modelDescription.xml":
                data = description(data)
            if status_layer is not None and item.filename == binary:
                out.writestr(f"binaries/linux64/{STATUS_LAYER_INNER}", data)
                data = status_layer.read_bytes()
            out.writestr(item.filename, data)
    return target
