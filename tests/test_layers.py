"""The package's layers import one way (docs/architecture.md, Layers), function-level imports included,
and the controller never sees what defines the truth."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "vservo_cli"

LAYERS = ["core", "kernels", "vision", "robot", "control", "sim", "io", "experiment", "reporting", "cli"]
# What each layer may import besides itself. The package's root (its lazy exports and the
# re-exports kept for the flat layout) stands above every layer: only the commands read it.
ALLOWED = {
    "core": {"kernels"},
    "kernels": set(),
    "vision": {"core", "kernels"},
    "robot": {"core", "kernels"},
    "control": {"core", "kernels", "vision", "robot"},
    "sim": {"core", "kernels", "vision", "robot", "control"},
    "io": {"core", "robot"},
    "experiment": {"core", "kernels", "vision", "robot", "control", "sim", "io"},
    "reporting": {"core", "kernels", "vision", "robot", "control", "sim", "io", "experiment"},
    "cli": {*LAYERS, "<root>"},
}
# The only libraries the library imports inside functions: heavy, and needed by few commands (so that
# `vservo track` loads no Pinocchio, `vservo pose` no OpenCV). The commands themselves (cli/, and the
# package's lazy exports) import everything inside their functions, so that `vservo --help` is instant;
# the kernels' dispatch tries its compiled module there.
LAZY_LIBRARIES = {
    "cv2", "pinocchio", "scipy", "rosbags", "mcap", "mcap_protobuf", "mcap_ros2",
    "dask", "distributed", "matplotlib", "SALib", "markdown_it", "rich", "pyarrow",
    "ctypes", "pupil_apriltags",
}  # fmt: skip
LAZY_ANYTHING = {"cli", "<root>", "kernels"}


def layer_of(module: str) -> str:
    """'vservo_cli.vision.pose' -> 'vision'; the package itself and its root modules -> '<root>'."""
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in LAYERS) else "<root>"


def _is_module(name: str, package: Path) -> bool:
    """Whether ``name`` (dotted) is a module or a package of ``package``'s tree."""
    where = package.parent.joinpath(*name.split("."))
    return name.startswith(package.name + ".") and (where.with_suffix(".py").is_file() or where.is_dir())


def imports(path: Path, package: Path = PACKAGE) -> list[tuple[str, int, bool]]:
    """Every module a file of ``package`` imports: (module, line, inside a function)."""
    module = ".".join(path.relative_to(package.parent).with_suffix("").parts)
    parent = module if path.name == "__init__.py" else module.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    inner = {
        id(n) for f in ast.walk(tree) if isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef)
        for n in ast.walk(f) if n is not f
    }  # fmt: skip
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join([*parent.split(".")[: len(parent.split(".")) - node.level + 1], base]).strip(".")
            names = [f"{base}.{a.name}" if _is_module(f"{base}.{a.name}", package) else base for a in node.names]
        else:
            continue
        found += [(n, node.lineno, id(node) in inner) for n in names]
    return found


def back_arrows(package: Path = PACKAGE) -> list[str]:
    """Each import that goes against the table, and each function-level import of anything but a
    heavy optional library."""
    wrong = []
    for path in sorted(package.rglob("*.py")):
        here = layer_of(".".join(path.relative_to(package.parent).with_suffix("").parts))
        for name, line, inside in imports(path, package):
            where = f"{path.relative_to(package.parent)}:{line} imports {name}"
            if inside and here not in LAZY_ANYTHING and name.split(".")[0] not in LAZY_LIBRARIES:
                wrong.append(f"{where} inside a function")
            if not name.startswith("vservo_cli"):
                continue
            there = layer_of(name)
            if here != "<root>" and there != here and there not in ALLOWED[here]:
                wrong.append(f"{where}: {here} may not import {there}")
    return wrong


def module_of(path: Path, package: Path = PACKAGE) -> str:
    """'…/vservo_cli/vision/pose.py' -> 'vservo_cli.vision.pose'; a package's __init__ -> the package."""
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def cycles(package: Path = PACKAGE) -> list[list[str]]:
    """Every cycle of imports between the package's modules, a layer's own included (function-level
    imports too): each strongly connected component of more than one module, sorted (Tarjan's
    algorithm). An import of ``a.b.c`` is an arrow to that module, not to the packages around it, and
    a module's import from its own package (a compiled module beside it) is no arrow."""
    graph: dict[str, set[str]] = {}
    for path in sorted(package.rglob("*.py")):
        here = module_of(path, package)
        graph[here] = {
            n for n, _, _ in imports(path, package)
            if n.startswith(package.name + ".") and not f"{here}.".startswith(f"{n}.")  # not itself, nor its package
        }  # fmt: skip
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def test_every_import_goes_down_the_layers():
    assert back_arrows() == []


def with_appended(tmp_path, module: str, text: str) -> tuple[Path, Path]:
    """A copy of the package with ``text`` appended to ``module`` (a path below the package); the
    copy and that file."""
    import shutil

    copy = tmp_path / "vservo_cli"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("*.so", "__pycache__"))
    path = copy / module
    path.write_text(path.read_text() + text)
    return copy, path


def test_a_back_arrow_is_caught(tmp_path):
    """An import of the simulator from the controller, injected into a copy of the package, fails."""
    copy, servo = with_appended(tmp_path, "control/servo.py", "\n\ndef _peek():\n    from vservo_cli.sim.world import World\n")
    where = f"vservo_cli/control/servo.py:{len(servo.read_text().splitlines())} imports vservo_cli.sim.world"
    assert back_arrows(copy) == [f"{where} inside a function", f"{where}: control may not import sim"]


def test_no_module_imports_itself_through_others():
    """No cycle of imports, not even inside one layer: each module can be read, and tested, knowing
    only what lies below it."""
    assert cycles() == []


def test_a_cycle_inside_a_layer_is_caught(tmp_path):
    """The judge importing the loop that imports it, injected into a copy of the package, is a cycle."""
    copy, _ = with_appended(tmp_path, "experiment/judge.py", "\n\nfrom vservo_cli.experiment.loop import LoopResult\n")
    assert back_arrows(copy) == []
    assert cycles(copy) == [["vservo_cli.experiment.judge", "vservo_cli.experiment.loop"]]


def test_the_controller_never_imports_the_truth():
    """Nothing under control/, nor the controller's flat-layout façade vservo_cli/servo.py, imports
    the simulator, the experiments or the commands, at any depth of a function."""
    for path in [*(PACKAGE / "control").rglob("*.py"), PACKAGE / "servo.py"]:
        for name, line, _ in imports(path):
            assert not name.startswith(("vservo_cli.sim", "vservo_cli.experiment", "vservo_cli.cli")), f"{path}:{line} {name}"
