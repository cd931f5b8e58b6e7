"""Arrows point down: each package imports only the layers docs/architecture.md allows."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rowsight"

ALLOWED = {
    "core": set(),
    "vision": {"core"},
    "detect": {"core", "vision"},
    "track": {"core", "vision"},
    "nav": {"core", "vision"},
    "act": {"core", "vision", "detect", "track", "nav"},
    "io": {"core"},
    "sim": {"core", "io"},
    "eval": {"core", "io"},
    "viz": {"core", "io"},
    "train": {"core", "vision", "detect", "nav", "io", "sim", "eval"},
    "console": {"core", "io", "act", "viz"},
    "apps": {"core", "vision", "detect", "track", "nav", "act", "io", "sim", "eval", "viz", "console"},
    "ros": {"core", "vision", "detect", "track", "nav", "act", "io", "sim", "eval", "viz", "console", "apps"},
    "cli": {"core", "vision", "detect", "track", "nav", "act", "io", "sim", "eval", "viz", "console", "apps",
            "train"},
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        for n in names:
            parts = n.split(".")
            if parts[0] == "rowsight" and len(parts) > 1:
                found.add(parts[1])
    return found


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_layer_imports(package):
    bad = []
    for path in sorted((SRC / package).rglob("*.py")):
        for target in _imports(path) - ALLOWED[package] - {package}:
            if target in ALLOWED:
                bad.append(f"{path.relative_to(SRC)} imports rowsight.{target}")
    assert not bad, "\n".join(bad)


def test_every_package_is_listed():
    packages = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert packages - {"configs"} <= set(ALLOWED)
