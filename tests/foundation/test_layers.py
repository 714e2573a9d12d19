"""The motion CPU's layers import only downwards (docs/architecture.md, "Layers in motion_cpu").

    behaviour  ->  learning, actuation, planning
    learning   ->  planning
    actuation  ->  planning
    planning   ->  (nothing of motion_cpu)

Every import in a layer's modules counts, also one inside a function or under ``TYPE_CHECKING``:
a deferred import is still an arrow back up.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = "motion_cpu"
#: What each layer of motion_cpu may import from motion_cpu besides itself.
ALLOWED: dict[str, frozenset[str]] = {
    "planning": frozenset(),
    "learning": frozenset({"planning"}),
    "actuation": frozenset({"planning"}),
    "behaviour": frozenset({"learning", "actuation", "planning"}),
}


def imported_modules(source: str, module: str) -> list[tuple[int, str]]:
    """Every module ``source`` (the text of ``module``, dotted) imports: (line, dotted name)."""
    package = module.rsplit(".", 1)[0]
    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolved against the importing module's package
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((node.lineno, name))
            # ``from motion_cpu import behaviour`` imports a layer by name
            out.extend((node.lineno, f"{name}.{alias.name}") for alias in node.names if name == PACKAGE)
    return out


def violations(source: str, module: str) -> list[str]:
    """Imports of ``module`` that go up or sideways against ``ALLOWED``."""
    layer = module.split(".")[1]
    found = []
    for line, name in imported_modules(source, module):
        parts = name.split(".")
        if parts[0] != PACKAGE or len(parts) < 2 or parts[1] == layer:
            continue
        if parts[1] not in ALLOWED[layer]:
            found.append(f"{module}:{line} imports {name}")
    return found


def layer_modules() -> list[tuple[str, Path]]:
    modules = []
    for layer in ALLOWED:
        for path in sorted((REPO / PACKAGE / layer).rglob("*.py")):
            rel = path.relative_to(REPO).with_suffix("")
            modules.append((".".join(rel.parts), path))
    return modules


def test_every_layer_of_motion_cpu_is_listed():
    layers = {p.name for p in (REPO / PACKAGE).iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert layers == set(ALLOWED), "a new folder in motion_cpu needs its place in ALLOWED and in docs/architecture.md"


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_a_layer_imports_only_the_layers_below_it(layer):
    found = [v for module, path in layer_modules() if module.split(".")[1] == layer
             for v in violations(path.read_text(encoding="utf-8"), module)]
    assert not found, "imports against the layering rule:\n" + "\n".join(found)


@pytest.mark.parametrize("source", [
    "from motion_cpu.behaviour.segmentation import Gesture\n",
    "import motion_cpu.actuation.clip\n",
    "def f():\n    from motion_cpu.actuation import player\n",
    "from ..actuation.clip import Clip\n",
    "from motion_cpu import behaviour\n",
])
def test_the_check_sees_an_arrow_back_up(source):
    assert violations(source, "motion_cpu.planning.fit")


def test_the_check_lets_an_import_downwards_or_within_pass():
    source = ("from motion_cpu.planning.clip import Clip\nfrom motion_cpu.learning.segmentation import Gesture\n"
              "from .knowledge_base import KnowledgeBase\nimport numpy as np\n")
    assert violations(source, "motion_cpu.learning.learner") == []
