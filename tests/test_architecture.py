"""The package's structure: no import circle, no upward import between the layers of
docs/architecture.md, no private name imported from another module, hollow/ and solid/ apart,
sweep/ reaching the kinds only through the registry (plan.KINDS), and no module below the scenario's layer reading a scenario's ``.spec`` (values are handed down)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "fingerlift"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> list[tuple[str, list[str], int]]:
    """(module imported, names taken from it, line) for every import of ``path``, lazy ones too."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names if a.name.split(".")[0] == "fingerlift"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "fingerlift":
                continue
            names = [a.name for a in node.names]
            # "from pkg import mod" imports the module pkg.mod
            subs = [n for n in names if (PACKAGE.parent / (target + "." + n).replace(".", "/")).with_suffix(".py").exists()
                    or (PACKAGE.parent / (target + "." + n).replace(".", "/") / "__init__.py").exists()]
            for n in subs:
                out.append((f"{target}.{n}", [], node.lineno))
            rest = [n for n in names if n not in subs]
            if rest or not subs:
                out.append((target, rest, node.lineno))
    return out


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}
GRAPH = {m: imports(p) for m, p in MODULES.items()}


def layers() -> dict[str, int]:
    """Top-level name (module or sub-package) -> layer, from the table in docs/architecture.md."""
    table = {}
    for line in (ROOT / "docs" / "architecture.md").read_text().splitlines():
        m = re.match(r"^\|\s*(\d+)\s*\|(.*)\|\s*$", line)
        if m:
            for name in re.findall(r"`([\w.]+)`", m.group(2)):
                table[name] = int(m.group(1))
    return table


def top(module: str) -> str:
    return module.split(".")[1] if "." in module else "__init__"


def test_every_module_has_a_layer():
    table = layers()
    missing = sorted({top(m) for m in MODULES if top(m) != "__init__"} - set(table))
    assert not missing, f"modules without a layer in docs/architecture.md: {missing}"


def test_no_upward_import():
    table = layers()
    bad = []
    for m, deps in GRAPH.items():
        if m == "fingerlift":
            continue  # the package's face re-exports the API
        for dep, _, line in deps:
            if dep == "fingerlift":
                bad.append(f"{m}:{line} imports the package's face")
            elif table[top(dep)] > table[top(m)]:
                bad.append(f"{m}:{line} (layer {table[top(m)]}) imports {dep} (layer {table[top(dep)]})")
    assert not bad, "\n".join(bad)


def test_hollow_and_solid_do_not_import_each_other():
    bad = [f"{m}:{line} imports {dep}" for m, deps in GRAPH.items() for dep, _, line in deps
           if {top(m), top(dep)} == {"hollow", "solid"}]
    assert not bad, "\n".join(bad)


#: The kinds' packages that sweep/ never imports: it reaches what a kind does only through the
#: registry (``plan.KINDS``: the kind's ``sweeper = "module:Class"``, whose backend lives beside
#: its kind, e.g. ``hollow/sweeper.py``, ``solid3d/sweeper.py``).
SWEEP_NEVER_IMPORTS = ("hollow", "solid", "solid3d")


def sweep_kind_imports(graph: dict) -> list[str]:
    """Imports of a kind's package (:data:`SWEEP_NEVER_IMPORTS`) by a module of sweep/, lazy ones too."""
    return [f"{m}:{line} imports {dep}" for m, deps in graph.items() if top(m) == "sweep"
            for dep, _, line in deps if top(dep) in SWEEP_NEVER_IMPORTS]


def test_the_sweep_reaches_the_kinds_only_through_the_registry():
    bad = sweep_kind_imports(GRAPH)
    assert not bad, "\n".join(bad)


def test_the_sweep_rule_sees_a_planted_import(tmp_path):
    """The rule can fail: a sweep module importing hollow/ (at the top or inside a function) or
    solid/ is reported; one importing the registry is not."""
    planted = tmp_path / "fingerlift" / "sweep" / "x.py"
    planted.parent.mkdir(parents=True)
    planted.write_text("from ..hollow.cspace import HollowCSpace\nfrom ..plan import KINDS\n\n\n"
                       "def f():\n    from ..solid import space\n")
    global PACKAGE
    saved, PACKAGE = PACKAGE, tmp_path / "fingerlift"
    try:
        graph = {"fingerlift.sweep.x": imports(planted)}
    finally:
        PACKAGE = saved
    assert sweep_kind_imports(graph) == ["fingerlift.sweep.x:1 imports fingerlift.hollow.cspace",
                                         "fingerlift.sweep.x:6 imports fingerlift.solid"]


def test_no_private_name_from_another_module():
    bad = [f"{m}:{line} takes {n} from {dep}" for m, deps in GRAPH.items() for dep, names, line in deps
           for n in names if n.startswith("_") and dep != m]
    assert not bad, "\n".join(bad)


def test_no_import_circle():
    edges = {m: {d for d, _, _ in deps if d in MODULES and d != m} for m, deps in GRAPH.items()}
    # a sub-package's modules import its __init__ implicitly; only explicit imports count here
    state, stack, circles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(edges[m]):
            if state.get(d) == 1:
                circles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m)
    assert not circles, "\n".join(" -> ".join(c) for c in circles)


@pytest.mark.parametrize("checker", [m for m in MODULES if top(m) == "certcheck"])
def test_the_certificate_checker_shares_no_code(checker):
    assert not GRAPH[checker], f"{checker} must import nothing of fingerlift: {GRAPH[checker]}"


def spec_reads(path: Path) -> list[int]:
    """Lines of ``path`` that read an attribute named ``spec`` (``scenario.spec``, ``x.spec.grasp``)."""
    return sorted({node.lineno for node in ast.walk(ast.parse(path.read_text()))
                   if isinstance(node, ast.Attribute) and node.attr == "spec"})


def test_nothing_below_the_scenario_reads_its_spec():
    """Modules below the scenario's layer (fem, geometry, ...) are handed values (Grasp, Placement,
    numbers), never a scenario to read ``.spec`` from: the import test cannot see such a read."""
    table = layers()
    bad = [f"{m}:{line} reads .spec" for m, p in MODULES.items() if m != "fingerlift"
           and table[top(m)] < table["scenario"] for line in spec_reads(p)]
    assert not bad, "\n".join(bad)


def test_the_spec_rule_sees_a_planted_read(tmp_path):
    """The rule can fail: a ``.spec`` read, even behind a getattr-free chain, is found."""
    planted = tmp_path / "x.py"
    planted.write_text("def of(scenario):\n    return scenario.spec.material.young\n")
    assert spec_reads(planted) == [2]
    assert layers()["fem"] < layers()["scenario"]


#: Modules that still ask which kind a scenario is outside the registry (plan.KINDS): the engines'
#: export and replay (their scene differs per kind) and the kinds' own packages and the scenario,
#: which define what a kind is.
KIND_SWITCH_ALLOWED = ("fingerlift.plan", "fingerlift.scenario", "fingerlift.engines", "fingerlift.hollow.plan",
                       "fingerlift.solid", "fingerlift.fem", "fingerlift.viz")
OBJECT_KINDS = {"hollow", "solid", "solid3d"}


def kind_switches(path: Path) -> list[int]:
    """Lines comparing something named ``kind`` (``scenario.kind``, ``kind``) with an object kind's
    name (``==``, ``!=``, ``in``, ``not in``)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        named = any((isinstance(s, ast.Attribute) and s.attr == "kind") or (isinstance(s, ast.Name) and s.id == "kind")
                    for s in sides)
        strings = {c.value for s in sides for c in ast.walk(s) if isinstance(c, ast.Constant) and isinstance(c.value, str)}
        if named and strings & OBJECT_KINDS:
            out.add(node.lineno)
    return sorted(out)


def test_the_kind_is_switched_only_in_the_registry():
    """sweep/, the certifier, output and the CLI ask plan.KINDS, never ``kind == "hollow"``."""
    bad = [f"{m}:{line} switches on the object kind" for m, p in MODULES.items()
           if not any(m == a or m.startswith(a + ".") for a in KIND_SWITCH_ALLOWED) for line in kind_switches(p)]
    assert not bad, "\n".join(bad)


def test_the_kind_rule_sees_a_planted_switch(tmp_path):
    planted = tmp_path / "x.py"
    planted.write_text("def f(sc):\n    if sc.kind == 'solid':\n        return 1\n    return kind in ('hollow',)\n")
    assert kind_switches(planted) == [2, 4]


def test_the_walker_sees_a_planted_upward_import(tmp_path):
    """The checks can fail: a lower module importing a higher one is reported."""
    table = layers()
    assert table["fem"] < table["hollow"]
    planted = tmp_path / "fingerlift" / "fem" / "x.py"
    planted.parent.mkdir(parents=True)
    planted.write_text("from ..hollow.cspace import _U\n")
    global PACKAGE
    saved, PACKAGE = PACKAGE, tmp_path / "fingerlift"
    try:
        (dep, names, _), = imports(planted)
    finally:
        PACKAGE = saved
    assert dep == "fingerlift.hollow.cspace" and names == ["_U"]
