"""The package's floors (docs/architecture.md), kept by reading every module's imports.

Each module belongs to a floor; a module imports only from its own floor or below, the import
graph has no circle, and no module imports a casadi-am module inside a function, except one
whose import needs an optional extra (it would fail without it).
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "casadi_am"

FLOORS = [
    "exceptions timing interrupts io _version scenarios",
    "compiled fastfn",
    "model",
    "tracking",
    "backends",
    "allocation",
    "native",
    "controllers",
    "sim",
    "plots report bench studies",
    "codegen",
    "demo",
    "cli __main__ __init__",
]
"""From the ground floor up; a name is a top-level module or subpackage of ``casadi_am``."""
FLOOR = {name: i for i, names in enumerate(FLOORS) for name in names.split()}


def _module(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _room(module: str) -> str:
    """The floor name of ``casadi_am.<room>...`` (the package itself: ``__init__``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _type_checking_only(tree: ast.Module) -> set[int]:
    """ids of the import nodes under ``if TYPE_CHECKING:`` (annotations, never run)."""
    ids: set[int] = set()
    for node in tree.body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            ids.update(id(n) for n in ast.walk(node))
    return ids


def _submodules(root: Path, target: str, node: ast.ImportFrom) -> list[str]:
    """``from pkg import a, b``: the submodules ``pkg.a``, ``pkg.b`` where they are modules,
    else ``pkg`` itself."""
    folder = root.joinpath(*target.split("."))
    subs = [
        f"{target}.{a.name}"
        for a in node.names
        if (folder / f"{a.name}.py").is_file() or (folder / a.name / "__init__.py").is_file()
    ]
    return subs or [target]


def _imports(root: Path = ROOT) -> list[tuple[str, str, int, bool]]:
    """Every import of a casadi-am module under ``root``: (importer, imported, line, inside a
    function)."""
    found = []
    for path in sorted((root / "casadi_am").rglob("*.py")):
        me = _module(path, root)
        package = me if path.name == "__init__.py" else me.rsplit(".", 1)[0]
        tree = ast.parse(path.read_text(encoding="utf-8"))
        top = {id(n) for n in tree.body}
        skip = _type_checking_only(tree)
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom) or id(node) in skip:
                continue
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").split(".")[0] == "casadi_am":
                target = str(node.module)
            else:
                continue
            for name in _submodules(root, target, node):
                found.append((me, name, node.lineno, id(node) not in top))
    return found


IMPORTS = _imports()


def test_every_room_has_a_floor():
    rooms = {_room(_module(p)) for p in PACKAGE.rglob("*.py")}
    assert rooms <= set(FLOOR), f"rooms without a floor in FLOORS: {sorted(rooms - set(FLOOR))}"


def test_no_import_runs_up_a_floor():
    up = [
        f"{a} -> {b} (line {line})"
        for a, b, line, _ in IMPORTS
        if FLOOR[_room(b)] > FLOOR[_room(a)]
    ]
    assert not up, "imports that run up a floor:\n" + "\n".join(up)


def test_the_import_graph_has_no_circle():
    graph: dict[str, set[str]] = {}
    for a, b, _, _ in IMPORTS:
        graph.setdefault(a, set()).add(b)
    state: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt] if nxt in path else [node, nxt]
            if nxt not in state and (circle := visit(nxt, [*path, nxt])):
                return circle
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (circle := visit(start, [start])):
            pytest.fail("import circle: " + " -> ".join(circle))


def _core_dependencies() -> set[str]:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    names = {"casadi_am", "__future__"}
    for req in meta["project"]["dependencies"]:
        names.add(req.split(">")[0].split("=")[0].split("[")[0].strip().replace("-", "_"))
    return names


def _needs_an_extra(module: str) -> bool:
    """The module imports, at its top, a package that is not a core dependency."""
    import sys

    path = PACKAGE.parent / (module.replace(".", "/") + ".py")
    tree = ast.parse(path.read_text(encoding="utf-8"))
    core, stdlib = _core_dependencies(), set(sys.stdlib_module_names)
    for node in tree.body:
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names = [node.module or ""]
        if any(n.split(".")[0] not in core | stdlib for n in names):
            return True
    return False


def test_no_function_imports_the_package_but_for_an_extra():
    local = [
        f"{a} -> {b} (line {line})"
        for a, b, line, inside in IMPORTS
        if inside and not _needs_an_extra(b)
    ]
    assert not local, "function-local imports (hoist them, or break the circle):\n" + "\n".join(
        local
    )


def test_the_walk_sees_a_planted_upward_local_import(tmp_path):
    """A rule that cannot fail proves nothing: a module planted in a copy of the tree, with a
    local import from the top floor, is found as both."""
    (tmp_path / "casadi_am" / "model").mkdir(parents=True)
    planted = tmp_path / "casadi_am" / "model" / "planted.py"
    planted.write_text("def f():\n    from ..cli import main\n    return main\n", encoding="utf-8")
    found = _imports(tmp_path)
    assert found == [("casadi_am.model.planted", "casadi_am.cli", 2, True)]
    assert FLOOR[_room(found[0][1])] > FLOOR[_room(found[0][0])]


def test_every_subpackage_is_installed():
    """pyproject lists the packages by hand: a new subpackage missing there would import
    from a clone and be absent from an installed wheel."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    listed = set(meta["tool"]["setuptools"]["packages"])
    found = {_module(p) for p in PACKAGE.rglob("__init__.py")}
    assert found <= listed, f"subpackages missing from pyproject.toml: {sorted(found - listed)}"


MAX_FUNCTION_LINES = 80
MAX_FILE_LINES = 600


def _sizes(root: Path) -> tuple[dict[str, int], dict[str, int]]:
    """Lines per module and per function (``module:function``) under ``root``."""
    files, functions = {}, {}
    for path in sorted(root.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        name = str(path.relative_to(root))
        files[name] = len(text.splitlines())
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                assert node.end_lineno is not None
                functions[f"{name}:{node.name}"] = node.end_lineno - node.lineno + 1
    return files, functions


def test_no_function_over_80_lines_and_no_file_over_600():
    """One rule per function, one concept per file: what a reader takes in at once."""
    files, functions = _sizes(PACKAGE)
    long_files = {k: n for k, n in files.items() if n > MAX_FILE_LINES}
    long_functions = {k: n for k, n in functions.items() if n > MAX_FUNCTION_LINES}
    assert not long_files, long_files
    assert not long_functions, long_functions


def test_the_size_walk_sees_a_planted_long_function(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    (tmp_path / "m.py").write_text(f"def long():\n{body}\n")
    _, functions = _sizes(tmp_path)
    assert functions["m.py:long"] == MAX_FUNCTION_LINES + 1
