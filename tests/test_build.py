"""The build of every edition: without a C compiler, a clear warning and the pythonfmu edition alone;
with one that fails, an error naming it (never a build that quietly leaves the native editions out)."""
from __future__ import annotations

import warnings

import pytest

import ehsfmu.build
from ehsfmu.build import build_all
from ehsfmu.fmi.native_edition import NativeBuildError
from ehsfmu.fmi.pythonfmu_edition import FMU_SCRIPTS


@pytest.mark.fmu
def test_without_a_c_compiler_the_build_warns_and_gives_the_pythonfmu_edition_alone(root, tmp_path, monkeypatch):
    monkeypatch.setattr(ehsfmu.build, "find_compiler", lambda: None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        build_all(root, out=tmp_path)
    messages = [str(w.message) for w in caught]
    assert any("no C compiler" in m and "only the pythonfmu edition is built" in m for m in messages)
    assert sorted(p.stem for p in (tmp_path / "fmus").glob("*.fmu")) == sorted(FMU_SCRIPTS)
    assert (tmp_path / "ssp" / "EHSForceControl.ssp").is_file()
    assert not (tmp_path / "ssp" / "native").exists() and not (tmp_path / "ssp" / "fmi3").exists()


@pytest.mark.fmu
def test_a_compiler_that_fails_is_an_error_naming_it(root, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    with pytest.raises(NativeBuildError, match="no-such-compiler"):
        build_all(root, out=tmp_path)
