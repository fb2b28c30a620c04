"""The tree is the architecture: pure models at the bottom, imports only downward."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "ehsfmu"
#: Subpackages, bottom up; a module may import its own layer and the layers below.
LAYERS = {"models": 0, "fmi": 1, "cosim": 1, "studies": 2, "app": 3}


def test_models_import_no_fmi_scipy_or_matplotlib():
    code = ("import sys, ehsfmu.models, ehsfmu.models.interfaces;"
            "import ehsfmu.models.plant, ehsfmu.models.plant_hf, ehsfmu.models.control, ehsfmu.models.backstepping,"
            " ehsfmu.models.pi_control, ehsfmu.models.reference, ehsfmu.models.disturbance;"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('fmpy', 'pythonfmu', 'scipy', 'matplotlib')"
            " or m.startswith(('ehsfmu.fmi', 'ehsfmu.cosim', 'ehsfmu.studies'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = path.relative_to(PACKAGE).parts[:-1]
            base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
            yield ".".join(base + tuple((node.module or "").split(".")))
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("ehsfmu."):
            yield node.module[len("ehsfmu."):]


@pytest.mark.parametrize("path", sorted(p for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE),
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_go_downward(path):
    layer = path.relative_to(PACKAGE).parts[0]
    for target in _imports(path):
        if target in ("", "__init__"):  # the package root (its version): it imports nothing on its own
            continue
        top = target.split(".")[0]
        assert top in LAYERS, f"{path.name} imports {target}, above the subpackages"
        assert LAYERS[top] < LAYERS[layer] or top == layer, f"{path.name} ({layer}) imports {target}"
