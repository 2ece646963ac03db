"""The layers of docs/architecture.md, checked on the source: every import points down.

base -> sims | acquisition -> analysis -> analysis.reports -> analysis.batch_summary ->
analysis.batch | testing -> cli. acquisition and sims do not
import each other, except the virtual rig (acquisition.virtual_rig), which drives the simulator
as its plant. No module imports another's private (underscore) names.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# Source folder -> import name (pyproject.toml's [tool.setuptools.package-dir]).
PACKAGE_DIRS = {"rigval": "rigval", "acquisition": "rigval.acquisition",
                "analysis": "rigval.analysis", "sims": "rigval.sims"}
# Layer of each package prefix; the longest matching prefix wins.
LAYERS = {"rigval": 0, "rigval.base": 0, "rigval.sims": 1, "rigval.acquisition": 1,
          "rigval.analysis": 2, "rigval.analysis.reports": 3, "rigval.analysis.batch": 3.5,
          "rigval.analysis.batch_summary": 3.4, "rigval.testing": 3.5, "rigval.cli": 4}
# The one sideways edge, documented in docs/architecture.md.
ALLOWED_SIDEWAYS = {("rigval.acquisition.virtual_rig", "rigval.sims")}


def _modules() -> dict[str, Path]:
    found = {}
    for folder, name in PACKAGE_DIRS.items():
        for path in (ROOT / folder).rglob("*.py"):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([name, *parts])] = path
    return found


MODULES = _modules()


def _package_prefix(module: str, table) -> str:
    return max((p for p in table if module == p or module.startswith(p + ".")), key=len)


def _imports(module: str, path: Path) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) for every import in the file."""
    is_package = path.name == "__init__.py"
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")
                anchor = anchor[: len(anchor) - node.level + (1 if is_package else 0)]
                base = ".".join(anchor + ([base] if base else []))
            out.append((base, [a.name for a in node.names], node.lineno))
    return out


def _violations() -> list[str]:
    problems = []
    for module, path in MODULES.items():
        own = _package_prefix(module, LAYERS)
        for target, names, line in _imports(module, path):
            if not (target == "rigval" or target.startswith("rigval.")):
                continue
            where = f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}:{line}"
            # `from rigval.x import y` may name a submodule y.
            for name in names or [""]:
                full = f"{target}.{name}" if f"{target}.{name}" in MODULES else target
                other = _package_prefix(full, LAYERS)
                if LAYERS[other] > LAYERS[own]:
                    problems.append(f"{where}: {module} ({own}) imports up: {full}")
                elif (LAYERS[other] == LAYERS[own] == 1 and other != own
                      and not any(module.startswith(a) and full.startswith(b)
                                  for a, b in ALLOWED_SIDEWAYS)):
                    problems.append(f"{where}: {module} imports sideways: {full}")
                if name.startswith("_") and not name.startswith("__") and full == target \
                        and target != module:
                    problems.append(f"{where}: {module} imports private {target}.{name}")
    return problems


def test_every_import_points_down():
    assert _violations() == []


def test_the_check_sees_an_upward_import(tmp_path, monkeypatch):
    """The checker itself: a sims module importing the CLI is reported."""
    fake = tmp_path / "bad.py"
    fake.write_text("from rigval.cli import main\nfrom rigval.analysis.align import _x\n")
    monkeypatch.setitem(MODULES, "rigval.sims.bad", fake)
    found = _violations()
    assert any("rigval.sims.bad" in p and "imports up" in p for p in found)
    assert any("imports private rigval.analysis.align._x" in p for p in found)


@pytest.mark.parametrize("layer", sorted(LAYERS))
def test_every_layer_has_modules(layer):
    assert any(m == layer or m.startswith(layer + ".") for m in MODULES)
