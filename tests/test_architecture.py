"""The rules docs/architecture.md states, checked: what imports MuJoCo, import cycles, the render stack and the
behaviour registry, the loop's size, private state read across objects."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from covmj.control.behaviours import REGISTRY

PACKAGE = Path(__file__).resolve().parent.parent / "covmj"
MODULES = {  # module name -> its file, for every module of the package (shipped data excluded)
    ".".join(("covmj", *f.relative_to(PACKAGE).with_suffix("").parts)).removesuffix(".__init__"): f
    for f in sorted(PACKAGE.rglob("*.py")) if "_data" not in f.parts}
TREES = {name: ast.parse(f.read_text()) for name, f in MODULES.items()}

#: Everything above the plant, and the kinematic plant: never MuJoCo (a MuJoCo run imports it lazily).
PHYSICS_FREE = ("covmj.control", "covmj.contacts", "covmj.plant", "covmj.placement", "covmj.metrics", "covmj.kinematic",
                "covmj.assembly", "covmj.sim", "covmj.recorder", "covmj.scenario", "covmj.geometry", "covmj.specs")


def _imports(name: str, tree: ast.AST) -> set[str]:
    """Modules of covmj that ``name`` imports anywhere in its file: at the top, inside functions (lazy) and
    under ``if TYPE_CHECKING`` alike."""
    package = name if MODULES[name].name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            # ``from a import b``: b may be a module of a, or a name in a
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base for alias in node.names]
        for target in targets:
            while target and target not in MODULES:  # ``import a.b.c`` of a name: its module
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


GRAPH = {name: _imports(name, tree) for name, tree in TREES.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    sys.setrecursionlimit(max(10_000, sys.getrecursionlimit()))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_import_graph_has_no_cycles_lazy_and_type_checking_imports_counted() -> None:
    assert GRAPH["covmj.sim"] >= {"covmj.assembly", "covmj.plant"}  # the graph sees real edges
    assert _cycles(GRAPH) == []


def test_a_cycle_is_found_when_there_is_one() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_control_and_everything_above_the_plant_import_no_mujoco_in_a_fresh_interpreter() -> None:
    names = sorted(n for n in MODULES if n.startswith(PHYSICS_FREE))
    assert "covmj.control.stack" in names and "covmj.sim" in names
    code = ("import importlib, sys\n"
            f"for name in {names!r}:\n"
            "    importlib.import_module(name)\n"
            "bad = sorted(m for m in sys.modules if m == 'mujoco' or m.startswith('mujoco.'))\n"
            "print('MUJOCO' if bad else 'CLEAN', bad[:3])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("CLEAN"), out.stdout


def test_nothing_that_must_stay_physics_free_imports_mujoco_directly_or_lazily() -> None:
    # Lazy imports inside functions are allowed only where the module builds MuJoCo parts on request.
    allowed_lazy = {"covmj.assembly": {"covmj.physics.plant"}, "covmj.sim": set()}
    for name, imported in GRAPH.items():
        if not name.startswith(PHYSICS_FREE):
            continue
        physics = {m for m in imported if m.startswith("covmj.physics") or m.startswith("covmj.render")}
        assert physics <= allowed_lazy.get(name, set()), (name, physics)
        top = {alias.name for node in TREES[name].body if isinstance(node, (ast.Import, ast.ImportFrom))
               for alias in node.names} | {node.module for node in TREES[name].body
                                           if isinstance(node, ast.ImportFrom) and node.module}
        assert "mujoco" not in top, name


def _render_modules() -> list[str]:
    return [n for n in MODULES if n.startswith("covmj.render") or n.rsplit(".", 1)[-1] in
            ("playback", "frames", "overlays", "render")]


def _kind_names(tree: ast.AST, kinds: set[str]) -> list[tuple[int, str]]:
    """Behaviour kinds a module branches or keys on: compared (==, !=, in) or a dict key."""
    found = []
    for node in ast.walk(tree):
        parts = []
        if isinstance(node, ast.Compare):
            for part in [node.left, *node.comparators]:
                parts += part.elts if isinstance(part, (ast.Tuple, ast.List, ast.Set)) else [part]
        elif isinstance(node, ast.Dict):
            parts = [k for k in node.keys if k is not None]
        found += [(p.lineno, p.value) for p in parts if isinstance(p, ast.Constant) and p.value in kinds]
    return found


def test_the_render_stack_names_no_behaviour_kind() -> None:
    modules = _render_modules()
    assert modules, "no render modules found"
    named = {n: _kind_names(TREES[n], set(REGISTRY)) for n in modules}
    assert {n: found for n, found in named.items() if found} == {}


def test_the_kind_rule_sees_a_kind_named_in_a_branch() -> None:
    tree = ast.parse("if team.behaviour == 'crossing':\n    pass\ncolours = {'coverage': 1}\n")
    assert _kind_names(tree, set(REGISTRY)) == [(1, "crossing"), (3, "coverage")]


def _stored_attributes(class_name: str) -> set[str]:
    for tree in TREES.values():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef) and node.name == class_name:
                return {a.attr for a in ast.walk(node) if isinstance(a, ast.Attribute) and isinstance(a.ctx, ast.Store)
                        and isinstance(a.value, ast.Name) and a.value.id == "self"}
    raise AssertionError(f"no class {class_name}")


def test_the_loop_keeps_its_attribute_budget() -> None:
    # dm_control's Environment has 7; ours sequences a plant, a control stack, labelling, border, recorder.
    attributes = _stored_attributes("Simulation")
    assert "plant" in attributes and "control" in attributes
    assert len(attributes) <= 12, sorted(attributes)


#: The only underscore names used across objects: the bindings' raw pointers (no public spelling), and
#: ``os._exit``, the documented way for a worker to end without running its parent's clean-up.
ALLOWED_PRIVATE = {("covmj.physics.native", "_address"), ("covmj.experiments.worker", "_exit")}


def test_no_private_state_is_read_across_objects() -> None:
    crossings = set()
    for name, tree in TREES.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                    continue
                crossings.add((name, node.attr))
    assert crossings - ALLOWED_PRIVATE == set()


@pytest.mark.parametrize("kind", sorted(REGISTRY))
def test_every_behaviour_is_registered_by_its_class_alone(kind: str) -> None:
    cls = REGISTRY[kind]
    assert cls.kind == kind and "kind" in cls.__dict__
    module = cls.__module__
    listed = [n for n, tree in TREES.items() for node in ast.walk(tree)
              if isinstance(node, ast.Name) and node.id == cls.__name__ and n != module
              and not n.startswith("covmj.control.behaviours")]
    # Outside its own package, only modules that build or test that very behaviour may name the class.
    assert all(not n.startswith(("covmj.sim", "covmj.assembly", "covmj.scenario", "covmj.render")) for n in listed), listed
