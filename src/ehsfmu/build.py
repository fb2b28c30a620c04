"""Build every edition of the project's FMUs and the SSP packages that wire them.

``build_all`` is what ``python build_fmu.py`` and ``ehsfmu build`` run:

- the pythonfmu edition (:mod:`ehsfmu.fmi.pythonfmu_edition`) into ``fmus/`` and one
  package per SSD of ``ssp/`` into ``ssp/``;
- the native editions (:mod:`ehsfmu.fmi.native_edition`), FMI 2.0 into ``fmus/native/``
  and FMI 3.0 into ``fmus/fmi3/``, each with the same packages in ``ssp/native/`` and
  ``ssp/fmi3/``: the same SSDs, only the FMU files differ, and the packages of FMI 3.0
  FMUs are SSP 2.0 (:func:`ehsfmu.cosim.ssp.pack_ssp` chooses the version by the FMUs);
- SSP 1.0 copies of the FMI 3.0 packages in ``ssp/fmi3/ssp1/`` (:data:`SSP1_COPIES`): SSP
  2.0 is the version that defines FMI 3.0 components, but several engines that load
  FMI 3.0 FMUs read SSP 1.0 only, or (OMSimulator) only SSP 1.0's type names. They sit
  below ``ssp/fmi3/`` so that a scan of ``ssp/fmi3/*.ssp`` finds one package per system;
- the cross-check reference results (:mod:`ehsfmu.fmi.crosscheck`) into ``fmus/cross-check/``.

Without a C compiler the native editions are left out with a warning.
"""
from __future__ import annotations

import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from .cosim.ssp import pack_ssp
from .fmi.crosscheck import write_cross_check
from .fmi.native_edition import build_native_editions, find_compiler
from .fmi.pythonfmu_edition import FMU_SCRIPTS, build_fmu, compile_status_layer

__all__ = ["build_all", "EDITIONS", "SSP1_COPIES"]

#: Folder of each edition's FMUs (under ``fmus/``) and packages (under ``ssp/``), by edition name.
EDITIONS = {"pythonfmu": "", "native": "native", "fmi3": "fmi3"}

#: Folder (under ``ssp/``) of the SSP 1.0 copies of an edition's packages, for the editions whose
#: packages are SSP 2.0: the same SSD and SSVs byte for byte as the FMI 2.0 packages, the same FMUs
#: as the SSP 2.0 packages, and the same file names as both.
SSP1_COPIES = {"fmi3": Path(EDITIONS["fmi3"]) / "ssp1"}


def build_all(root: Path, fmus_only: bool = False, out: Path | None = None, status_layer: bool = True,
              native: bool = True) -> list[Path]:
    """Build every edition's FMUs into ``out/fmus`` and, unless ``fmus_only``, the SSPs into ``out/ssp``.

    ``status_layer=False`` keeps pythonfmu's binary as the pythonfmu FMUs' binary
    (:mod:`ehsfmu.fmi.pythonfmu_edition`); ``native=False`` leaves the native editions out.
    ``out`` defaults to the project folder ``root``.
    """
    out = root if out is None else Path(out)
    fmu_dir, ssp_dir = out / "fmus", out / "ssp"
    fmu_dir.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(max_workers=2) as pool:
        # the Python work (the pythonfmu edition, the reference results) beside the native builds, which
        # mostly wait for the compilers
        pythonfmu = pool.submit(_build_pythonfmu, root, fmu_dir, status_layer)
        cross_check = pool.submit(write_cross_check, fmu_dir / "cross-check")
        native_built: list[Path] = []
        editions = ["pythonfmu", *(_build_native(fmu_dir, native_built) if native else [])]
        built = [*pythonfmu.result(), *native_built, *cross_check.result()]
    if not fmus_only:
        ssds = sorted((root / "ssp").glob("*.ssd"))
        for edition in editions:
            packages = [(ssp_dir / EDITIONS[edition], None)]
            if edition in SSP1_COPIES:
                packages.append((ssp_dir / SSP1_COPIES[edition], "1.0"))
            for target, version in packages:
                target.mkdir(parents=True, exist_ok=True)
                for ssd in ssds:
                    built.append(pack_ssp(ssd, fmu_dir / EDITIONS[edition], target / ssd.with_suffix(".ssp").name,
                                          version=version))
    return built


def _build_pythonfmu(root: Path, fmu_dir: Path, status_layer: bool) -> list[Path]:
    """The pythonfmu edition's FMUs, with the status layer as their binary unless ``status_layer`` is False."""
    with tempfile.TemporaryDirectory(prefix="ehsfmu_layer_") as tmp:
        layer = compile_status_layer(Path(tmp)) if status_layer else None
        return [build_fmu(root / "fmus" / f"{name}.py", fmu_dir, layer) for name in FMU_SCRIPTS]


def _build_native(fmu_dir: Path, built: list[Path]) -> list[str]:
    """Build the native editions into ``fmu_dir``; the names of those built."""
    if find_compiler() is None:
        warnings.warn("no C compiler (cc, gcc or $CC): only the pythonfmu edition is built", stacklevel=3)
        return []
    folders = {2: fmu_dir / EDITIONS["native"], 3: fmu_dir / EDITIONS["fmi3"]}
    # with a compiler, a failed build is an error (NativeBuildError with the compiler's message), never
    # a build that quietly leaves the native editions out
    built += build_native_editions(folders)
    return ["native", "fmi3"]
