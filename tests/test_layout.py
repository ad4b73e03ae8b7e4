"""The library's floor plan (issue 22): subpackages on floors, imports only sideways or down, no
cycles, no module reaching into another's private names, subpackage ``__init__``s that say what
lives there and import nothing."""

from __future__ import annotations

import ast
import graphlib

import qrmuscle
from qrmuscle.io.sources import NOT_RESULTS, PACKAGE_DIR, all_modules, imported_modules, module_file

MODULES = sorted(set(all_modules()) | NOT_RESULTS)


def _floor(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else None  # None: the top package (its version)


def _imports(name: str) -> set[str]:
    return imported_modules(module_file(name), name) - {name}


def test_every_module_lives_in_a_subpackage_on_a_named_floor():
    assert len(qrmuscle.FLOORS) >= 4
    subpackages = {p.name for p in PACKAGE_DIR.iterdir() if (p / "__init__.py").is_file()}
    assert subpackages == set(qrmuscle.FLOORS)
    assert not [p.name for p in PACKAGE_DIR.glob("*.py") if p.name != "__init__.py"]
    for floor in qrmuscle.FLOORS:  # the top package's docstring shows every floor
        assert f"    {floor}/" in qrmuscle.__doc__, floor


def test_no_import_runs_up_a_floor():
    rank = {f: i for i, f in enumerate(qrmuscle.FLOORS)}
    upward = []
    for name in MODULES:
        here = _floor(name)
        for dep in _imports(name):
            there = _floor(dep)
            if here is not None and there is not None and rank[there] > rank[here]:
                upward.append(f"{name} -> {dep}")
    assert not upward, upward


def test_the_module_graph_has_no_cycles():
    graph = {name: {d for d in _imports(name) if module_file(d).name != "__init__.py"}
             for name in MODULES}
    graphlib.TopologicalSorter(graph).prepare()  # raises CycleError naming the cycle


def _private_uses(name: str) -> list[str]:
    """Private names of other library modules that module ``name`` imports or reads."""
    path = module_file(name)
    tree = ast.parse(path.read_text())
    modules = {}  # local name -> library module it is bound to
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            deps = imported_modules(path, name)
            for alias in node.names:
                private = alias.name.startswith("_") and not alias.name.startswith("__")
                if private:
                    found.append(f"from {node.module or '.'} import {alias.name}")
                if any(d.endswith(f".{alias.name}") for d in deps):
                    modules[alias.asname or alias.name] = alias.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in modules and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            found.append(f"{node.value.id}.{node.attr}")
    return found


def test_no_module_uses_another_modules_private_names():
    bad = {name: uses for name in MODULES if (uses := _private_uses(name))}
    assert not bad, bad


def test_subpackage_inits_say_what_lives_there_and_import_nothing():
    for floor in qrmuscle.FLOORS:
        path = PACKAGE_DIR / floor / "__init__.py"
        tree = ast.parse(path.read_text())
        doc = ast.get_docstring(tree)
        assert doc and len(doc.split(".")[0]) > 40, floor  # a sentence, not a placeholder
        assert not [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))], floor
        modules = {p.stem for p in (PACKAGE_DIR / floor).glob("*.py")} - {"__init__"}
        names = next(n.value for n in tree.body if isinstance(n, ast.Assign)
                     and n.targets[0].id == "__all__")
        assert {ast.literal_eval(e) for e in names.elts} == modules, floor
        for module in modules:  # each module named in the docstring with its public names
            assert f"* {module}: " in doc, (floor, module)
