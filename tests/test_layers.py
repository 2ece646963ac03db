"""Layers point down: acquisition never imports analysis (only acquisition/virtual_rig may
import sims), and nothing below the CLI imports it. Checked on the source's import lines."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imports(folder: str) -> list[tuple[str, str]]:
    """(file, imported module) for every absolute rigval import under `folder`."""
    out = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            rel = str(path.relative_to(ROOT))
            out += [(rel, n) for n in names if n.startswith("rigval.")]
    return out


@pytest.mark.parametrize("folder, forbidden", [
    ("rigval/base", ("rigval.sims", "rigval.acquisition", "rigval.analysis", "rigval.cli")),
    ("sims", ("rigval.acquisition", "rigval.analysis", "rigval.cli")),
    ("acquisition", ("rigval.analysis", "rigval.cli")),
    ("analysis", ("rigval.cli",)),
])
def test_lower_layers_do_not_import_higher_ones(folder, forbidden):
    bad = [(f, m) for f, m in _imports(folder) if m.startswith(forbidden)]
    assert not bad


def test_only_the_virtual_rig_imports_the_simulator_from_acquisition():
    bad = [(f, m) for f, m in _imports("acquisition")
           if m.startswith("rigval.sims") and not f.startswith("acquisition/virtual_rig/")]
    assert not bad
