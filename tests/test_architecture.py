"""The package structure (docs/architecture.md): what each package may import, and no cycles."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"
OURS = ("biobiped_model", "biobiped_ros", "biobiped_data", "biobiped_sim", "biobiped_planning", "biobiped_control",
        "biobiped_viz", "biobiped_bringup", "biobiped_design")
# What each package may import of the others (the dependency graph, bottom up).
ALLOWED = {
    "biobiped_model": set(),
    "biobiped_ros": {"biobiped_model"},
    "biobiped_data": {"biobiped_model", "biobiped_ros"},
    "biobiped_sim": {"biobiped_model", "biobiped_ros", "biobiped_data"},
    "biobiped_planning": {"biobiped_model", "biobiped_ros", "biobiped_data", "biobiped_sim"},
    "biobiped_control": {"biobiped_model", "biobiped_ros"},
    "biobiped_viz": {"biobiped_model", "biobiped_ros", "biobiped_data", "biobiped_sim"},
    "biobiped_bringup": {"biobiped_model", "biobiped_ros", "biobiped_data", "biobiped_sim", "biobiped_planning",
                         "biobiped_control", "biobiped_viz"},
    "biobiped_design": {"biobiped_model", "biobiped_ros", "biobiped_data", "biobiped_sim", "biobiped_planning",
                        "biobiped_control", "biobiped_viz", "biobiped_bringup"},
}


def modules() -> dict[str, pathlib.Path]:
    """Every module of the project's packages: dotted name -> file."""
    out = {}
    for package in OURS:
        for path in sorted((SRC / package / package).rglob("*.py")):
            parts = path.relative_to(SRC / package).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def imports_of(path: pathlib.Path) -> set[str]:
    """Every module an import statement anywhere in the file names (inside functions too, but not
    under ``if TYPE_CHECKING:``)."""
    tree = ast.parse(path.read_text(), str(path))
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for b in node.body for n in ast.walk(b))
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)   # `from pkg import module`
    return found


def graph() -> dict[str, set[str]]:
    mods = modules()
    return {name: {m for m in imports_of(path) if m in mods and m != name} for name, path in mods.items()}


def test_the_model_package_imports_neither_ros_nor_mujoco_nor_the_other_packages():
    bad = []
    for name, path in modules().items():
        if not name.startswith("biobiped_model"):
            continue
        for imported in imports_of(path):
            top = imported.split(".")[0]
            if top in ("rclpy", "mujoco") or top.endswith("_msgs") or (top in OURS and top != "biobiped_model"):
                bad.append(f"{name} imports {imported}")
    assert not bad, "\n".join(bad)


def test_packages_import_only_what_the_dependency_graph_allows():
    bad = []
    for name, targets in graph().items():
        package = name.split(".")[0]
        for target in targets:
            other = target.split(".")[0]
            if other != package and other not in ALLOWED[package]:
                bad.append(f"{name} imports {target}")
    assert not bad, "\n".join(bad)


def test_the_simulator_imports_neither_foxglove_types_nor_rosbags():
    """Its scenes come through its hook (biobiped_sim.hooks), its bags through the data layer."""
    bad = [f"{name} imports {imported}" for name, path in modules().items() if name.startswith("biobiped_sim")
           for imported in imports_of(path)
           if imported.split(".")[0] in ("rosbags", "foxglove", "biobiped_viz") or "foxglove_msgs" in imported]
    assert not bad, "\n".join(bad)


BASES = {"biobiped_model": "ModelError", "biobiped_ros": "RosError", "biobiped_data": "DataError",
         "biobiped_sim": "SimError", "biobiped_planning": "PlanningError", "biobiped_viz": "VizError",
         "biobiped_bringup": "BringupError", "biobiped_design": "DesignError"}


def test_every_error_a_package_defines_derives_from_its_one_base():
    import importlib
    import inspect

    bad = []
    for package, base_name in BASES.items():
        base = getattr(importlib.import_module(f"{package}.errors"), base_name)
        for name in modules():
            if not name.startswith(package + ".") or name.startswith("biobiped_control"):
                continue
            try:
                module = importlib.import_module(name)
            except ImportError as err:           # e.g. the CLI's optional GL backend: say which
                bad.append(f"{name}: not importable here ({err})")
                continue
            for cls_name, cls in inspect.getmembers(module, inspect.isclass):
                if (cls.__module__ == name and issubclass(cls, Exception) and not issubclass(cls, base)):
                    bad.append(f"{name}.{cls_name} is not a {package}.errors.{base_name}")
    assert not bad, "\n".join(bad)


def absolute_from_imports(path: pathlib.Path) -> list[ast.ImportFrom]:
    """The file's absolute ``from X import a, b`` statements."""
    return [n for n in ast.walk(ast.parse(path.read_text(), str(path)))
            if isinstance(n, ast.ImportFrom) and n.module and n.level == 0]


def test_no_module_imports_a_private_name_of_another_package():
    bad = [f"{name} imports {node.module}: {part} is private to its package"
           for name, path in modules().items() for node in absolute_from_imports(path)
           if node.module.split(".")[0] in OURS and node.module.split(".")[0] != name.split(".")[0]
           for part in [a.name for a in node.names] + node.module.split(".")[1:] if part.startswith("_")]
    assert not bad, "\n".join(bad)


ROOT = SRC.parent


def places(needle: str) -> set[str]:
    """The project's Python files (src, tests, bench, scripts) whose code holds ``needle``."""
    out = set()
    for folder in ("src", "tests", "bench", "scripts"):
        for path in (ROOT / folder).rglob("*.py"):
            if "node_modules" not in path.parts and needle in path.read_text():
                out.add(str(path.relative_to(ROOT)))
    return out


def test_one_bag_reader_and_one_process_supervisor():
    """rosbags' reader is opened in the data layer's one reader (and by its test), and processes are
    started by the one supervisor; everything else goes through them."""
    this = str(pathlib.Path(__file__).relative_to(ROOT))
    reader = places("AnyReader" + "(") - {this}
    assert reader <= {"src/biobiped_data/biobiped_data/bags.py", "tests/test_bags.py"}, reader
    popen = places("subprocess.Popen" + "(") - {this}
    assert popen == {"src/biobiped_ros/biobiped_ros/processes.py"}, popen


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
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

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_between_the_projects_modules():
    # a module's package __init__ runs before it: importing a.b imports a too
    edges = {name: set(targets) for name, targets in graph().items()}
    found = cycles(edges)
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


BLOCKER = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {blocked!r}:
            raise ImportError('blocked for this test: ' + name)
        return None
sys.meta_path.insert(0, Block())
"""


@pytest.mark.parametrize("module", ["biobiped_control.controller_node", "biobiped_control.controller",
                                    "biobiped_control.law", "biobiped_control.core", "biobiped_control.kernel",
                                    "biobiped_control.compiled_loop"])
def test_the_controller_imports_where_mujoco_and_the_simulator_cannot(module):
    # the compiled loop's library is loaded too: biobiped_rt links rcl and the messages only
    load = "biobiped_control.compiled_loop.library()\n" if module.endswith("compiled_loop") else ""
    code = BLOCKER.format(blocked={"mujoco", "biobiped_sim", "biobiped_planning"}) + (
        f"import {module}\n" + load +
        "assert not any(m.split('.')[0] in ('mujoco', 'biobiped_sim', 'biobiped_planning') for m in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


def test_the_blocker_does_block():
    code = BLOCKER.format(blocked={"mujoco", "biobiped_sim"}) + "import biobiped_sim.plant\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "blocked for this test: biobiped_sim" in out.stderr


def test_every_model_module_imports_without_ros_or_mujoco():
    names = [n for n in modules() if n.startswith("biobiped_model")]
    code = BLOCKER.format(blocked={"mujoco", "rclpy"} | set(OURS) - {"biobiped_model"}) + "".join(
        f"import {n}\n" for n in names)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


def test_the_controllers_package_xml_names_neither_the_simulator_nor_mujoco():
    root = ET.parse(SRC / "biobiped_control" / "package.xml").getroot()
    depends = {e.text for e in root if e.tag.endswith("depend")}
    assert "biobiped_model" in depends and "biobiped_ros" in depends
    assert not depends & {"biobiped_sim", "biobiped_planning", "mujoco", "python3-mujoco"}, depends


def test_package_xml_dependencies_cover_the_imports():
    """Each package's package.xml names every project package its modules import."""
    missing = []
    for package in OURS:
        root = ET.parse(SRC / package / "package.xml").getroot()
        depends = {e.text for e in root if e.tag.endswith("depend")}
        used = {t.split(".")[0] for n, ts in graph().items() if n.split(".")[0] == package for t in ts}
        missing += [f"{package}: {u}" for u in sorted(used - {package} - depends)]
    assert not missing, missing
