"""The package's shape: imports point down the layers of docs/design.md, in letter and spirit.

The layer order (lowest first) is docs/design.md's "Layers" table:

    errors < se3 < models (with tools) < kinematics < collision < backends < trajectory
    < planning < control < tasks < reports < viewer < controller < export
    < runs (with runs.preview) < cli

The design puts viewer and reports on one line; reports sits just below the viewer because
the run-log schema lives in reports and the viewer replays run logs. ``runs`` is the run
session between the tasks and the CLI; the simulator ``preview`` belongs to it. It sits above
``export`` (and so above the controller emulator, whose URScript interpreter referees an
exported program): a run either drives the robot or writes its plan as a program, and the
command line makes one call into it either way.

Every ``import`` counts, including the ones inside functions (the optional heavy dependencies
and some of urctl's own modules are imported lazily there) and ``importlib.import_module("...")``
with a literal name. Only the CLI may import the ``urctl`` facade itself; ``urctl/__init__.py`` is the public facade
above every layer (its lazy ``urctl.plan`` wrapper imports planning on first use) and is not
checked.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"

LAYERS: dict[str, int] = {
    "errors": 0,
    "se3": 1,
    "models": 2,
    "tools": 2,
    "kinematics": 3,
    "collision": 4,
    "backends": 5,
    "calibration": 5,
    "trajectory": 6,
    "planning": 7,
    "control": 8,
    "tasks": 9,
    "reports": 10,
    "viewer": 11,
    "controller": 12,
    "export": 13,
    "runs": 14,
    "cli": 15,
    "__main__": 16,
}

DESIGN = Path(__file__).resolve().parent.parent / "docs" / "design.md"

#: Backend implementations: nothing outside its own backend borrows from them (the layer rule
#: in spirit; what is shared lives in ``backends/base.py`` or below). The run layer and the
#: backends' factory build them, the controller emulator serves on top of one.
IMPLEMENTATIONS = ("urctl.backends.sim", "urctl.backends.rtde")
MAY_BUILD_IMPLEMENTATIONS = ("urctl.backends", "urctl.runs", "urctl.controller", "urctl.cli")
#: the backend classes, and the rtde builder (connect: ur_rtde in a supervised child process)
BACKEND_CLASSES = ("SimRobot", "RtdeRobot", "connect")


def _sources() -> list[Path]:
    return sorted((SRC / "urctl").rglob("*.py"))


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imported(path: Path) -> list[tuple[str, int]]:
    """Every urctl module (or name inside one) that ``path`` imports, with its line."""
    module = _module_name(path)
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found: list[tuple[str, int]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            for alias in node.names:  # `from urctl import se3` imports the module urctl.se3
                sub = f"{name}.{alias.name}"
                is_module = (SRC / sub.replace(".", "/")).with_suffix(".py").exists() or (
                    SRC / sub.replace(".", "/") / "__init__.py"
                ).exists()
                found.append((sub if is_module or not node.module else name, node.lineno))
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute | ast.Name)
            and (getattr(node.func, "attr", None) or getattr(node.func, "id", None))
            == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            found.append((node.args[0].value, node.lineno))
    return [(name, line) for name, line in found if name.split(".")[0] == "urctl"]


def _layer(module: str) -> tuple[str, int] | None:
    parts = module.split(".")
    if len(parts) < 2:
        return None
    if parts[1] not in LAYERS:
        raise AssertionError(
            f"{module}: package {parts[1]!r} has no layer; add it to LAYERS here and to DESIGN.md"
        )
    return parts[1], LAYERS[parts[1]]


def test_every_module_has_a_layer() -> None:
    for path in _sources():
        module = _module_name(path)
        if module != "urctl":
            assert _layer(module) is not None


def test_imports_point_down_the_layers() -> None:
    upward: list[str] = []
    for path in _sources():
        module = _module_name(path)
        here = _layer(module)
        if here is None:  # the urctl facade
            continue
        for name, line in _imported(path):
            there = _layer(name)
            if there is None:  # `import urctl` / `from urctl import __version__`: the facade
                if here[1] < LAYERS["cli"]:
                    upward.append(f"{module}:{line} imports the urctl facade; import the layer")
                continue
            if there[1] > here[1] or (there[1] == here[1] and there[0] != here[0]):
                upward.append(f"{module}:{line} ({here[0]}) imports {name} ({there[0]})")
    assert not upward, "imports that do not point down:\n" + "\n".join(upward)


def test_layer_walker_sees_lazy_and_relative_imports(tmp_path: Path) -> None:
    """The walker itself: imports inside functions, relative ones and import_module count."""
    pkg = tmp_path / "urctl" / "tasks"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    src = pkg / "thing.py"
    src.write_text(
        "import importlib\n"
        "from . import pick_place\n"
        "def f():\n"
        "    from urctl.cli import output\n"
        "    importlib.import_module('urctl.viewer')\n"
    )
    global SRC
    saved, SRC = SRC, tmp_path
    try:
        names = [name for name, _ in _imported(src)]
    finally:
        SRC = saved
    assert names == ["urctl.tasks.pick_place", "urctl.cli", "urctl.viewer"]


def _design_layers() -> list[str]:
    """The first word of each row of docs/design.md's layer table (the code block under
    "## Layers")."""
    text = DESIGN.read_text()
    block = text.split("## Layers", 1)[1].split("```", 2)[1]
    return [line.split()[0] for line in block.splitlines() if line.strip()]


def test_design_lists_the_run_layer_and_preview_in_order() -> None:
    rows = _design_layers()
    assert "runs" in rows and "preview" in rows, rows
    # runs sits between the CLI and the viewer/reports, preview inside it, above the tasks
    assert rows.index("cli") < rows.index("runs") < rows.index("preview") < rows.index("tasks")
    assert rows.index("runs") < rows.index("viewer")
    assert (SRC / "urctl" / "runs" / "preview.py").is_file()
    assert not (SRC / "urctl" / "preview.py").exists()


def test_every_design_layer_has_its_place_here() -> None:
    """Each package row of the design's table is a layer of this test, in the same order."""
    rows = [r for r in _design_layers() if r in LAYERS]
    assert rows, "no layer rows found in docs/design.md"
    ranks = [LAYERS[r] for r in rows]
    assert ranks == sorted(ranks, reverse=True), list(zip(rows, ranks, strict=True))


def _implementation_imports(path: Path) -> list[tuple[str, str, int]]:
    """``(module, name, line)`` for every import of a backend implementation in ``path``
    (``name`` is the imported name, "" for ``import module``)."""
    found: list[tuple[str, str, int]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(a.name, "", node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found += [(node.module, a.name, node.lineno) for a in node.names]
    return [f for f in found if f[0].startswith(IMPLEMENTATIONS)]


def test_no_module_borrows_from_a_backend_implementation() -> None:
    """The layer rule in spirit: a constant or a type of the sim or the rtde backend stays
    there (``TYPE_CHECKING`` imports count too); outside them only the backend classes are
    imported, by the layers that build a backend."""
    borrowed: list[str] = []
    for path in _sources():
        module = _module_name(path)
        if module.startswith(IMPLEMENTATIONS):
            continue
        for name, what, line in _implementation_imports(path):
            builds = name in IMPLEMENTATIONS and what in BACKEND_CLASSES
            if not (builds and module.startswith(MAY_BUILD_IMPLEMENTATIONS)):
                borrowed.append(f"{module}:{line} imports {what or name} from {name}")
    assert not borrowed, "borrowed from a backend implementation:\n" + "\n".join(borrowed)


# --- a function reads in one screen (docs/design.md, "Size") ------------------------------

#: A function body longer than this many lines (def to last line) does not read in one screen.
MAX_LINES = 80
#: More parameters than this (self and cls aside) go into an options object.
MAX_PARAMS = 8

#: Why a long function of the rtde, collision, planning or controller layers is still on the
#: list below: not split yet (issue 23), a sequence of steps written inline.
_OWNER = "not split yet (issue 23): a sequence of steps written inline"
#: Why a function still takes more than MAX_PARAMS: a public constructor or function whose
#: keywords are its documented options; folding them into an options object changes the API.
#: Why one of the run, task, control, trajectory, kinematics or viewer functions still is.
_TODO = "not split yet (issue 23): a sequence of steps written inline"

#: The functions still longer than MAX_LINES, each with the reason it stays. A new long
#: function fails the test; one that got short enough must leave the list.
LONG_ALLOWED: dict[str, str] = {
    "backends/rtde/robot.py:RtdeRobot.__init__": _OWNER,
    "collision/checker.py:CollisionChecker.__init__": _OWNER,
    "collision/geometry.py:tool_capsules": _OWNER,
    "controller/__main__.py:add_arguments": _OWNER,
    "controller/script.py:ControlScript._process": _OWNER,
    # the stroke-order search's hot loop, under a time limit: split into calls it runs
    # slower, and a slower search returns a different (longer) order in the same time
    "tasks/draw/tour.py:neighbour_search": "the ordering search's hot loop (time-limited)",
}

#: The functions still taking more than MAX_PARAMS parameters, each with the reason (none
#: today: ``plan`` takes a PlanOptions, ``RtdeRobot`` an RtdeLink).
PARAMS_ALLOWED: dict[str, str] = {}


def _kernels(tree: ast.Module) -> set[str]:
    """Names of numba kernels: decorated with ``njit``/``jit``, or passed to a call of one
    (``_jit(_edge)``, ``numba.njit(cache=True)(_backward)``). Kernels are exempt: numba
    compiles one function, and its arguments are arrays, not knobs."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and any(
            "jit" in ast.unparse(d) for d in node.decorator_list
        ):
            names.add(node.name)
        elif isinstance(node, ast.Call) and "jit" in ast.unparse(node.func):
            names.update(a.id for a in node.args if isinstance(a, ast.Name))
    return names


def _functions() -> list[tuple[str, int, int]]:
    """Every function outside the kernels: ``("path.py:Class.name", lines, parameters)``."""
    out: list[tuple[str, int, int]] = []
    for path in _sources():
        tree = ast.parse(path.read_text(), str(path))
        kernels = _kernels(tree)
        rel = path.relative_to(SRC / "urctl").as_posix()

        def walk(node: ast.AST, prefix: str, rel: str = rel, kernels: set[str] = kernels) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, ast.ClassDef):
                    walk(child, prefix + child.name + ".")
                elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                    walk(child, prefix + child.name + ".")
                    if child.name in kernels:
                        continue
                    a = child.args
                    params = [*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg]
                    n = sum(p is not None for p in params)
                    if a.args and a.args[0].arg in ("self", "cls"):
                        n -= 1
                    lines = (child.end_lineno or child.lineno) - child.lineno + 1
                    out.append((f"{rel}:{prefix}{child.name}", lines, n))
                else:
                    walk(child, prefix)

        walk(tree, "")
    return out


def test_functions_read_in_one_screen_and_take_few_parameters() -> None:
    functions = _functions()
    long = {name: n for name, n, _ in functions if n > MAX_LINES}
    new = sorted(f"{name} ({n} lines)" for name, n in long.items() if name not in LONG_ALLOWED)
    assert not new, f"split into named steps (at most {MAX_LINES} lines each): {new}"
    stale = sorted(set(LONG_ALLOWED) - set(long))
    assert not stale, f"now short enough or gone, remove from LONG_ALLOWED: {stale}"
    many = {name: n for name, _, n in functions if n > MAX_PARAMS}
    new = sorted(f"{name} ({n})" for name, n in many.items() if name not in PARAMS_ALLOWED)
    assert not new, f"more than {MAX_PARAMS} parameters: use an options object: {new}"
    stale = sorted(set(PARAMS_ALLOWED) - set(many))
    assert not stale, f"now within {MAX_PARAMS}, remove from PARAMS_ALLOWED: {stale}"
