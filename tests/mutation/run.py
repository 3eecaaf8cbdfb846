"""Mutation testing of the safety-critical modules with cosmic-ray (``make mutate``).

Why cosmic-ray: it writes each mutant into the module's source file on disk and runs an
ordinary test command, so the numba-jitted kernels (kinematics/_fast.py) simply recompile
the mutant; mutmut 3 rewrites functions into trampolines, which numba cannot compile. Its
session database and line filter let each module's run be scoped to the functions that
matter and to the tests that cover them.

Each target below is run in a fresh copy of ``src/`` and ``tests/`` under
``build/mutate/`` (an interrupted run never leaves a mutant in the work tree), with its own
numba cache directory and the deterministic ``mutation`` hypothesis profile
(tests/conftest.py). A surviving mutant is either killed by a new test or listed in
``tests/mutation/equivalent.md`` (module, the line, the mutated line, and why it is
equivalent); listed ones count as equivalent, not as survivors.

    python tests/mutation/run.py              # every target (make mutate; ~1 h niced)
    python tests/mutation/run.py --ci         # the CI subset (< 2 min); exit 1 on a survivor
    python tests/mutation/run.py ik safety    # named targets only
    python tests/mutation/run.py --tests-from DIR   # score another checkout's tests (before/after)
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EQUIVALENT_MD = ROOT / "tests" / "mutation" / "equivalent.md"

#: Operators left out, to keep a full run near an hour on the shared 2-core machine: of the
#: binary operators only the inverse swaps (+ <-> -, * <-> /) are kept (the bitwise, shift,
#: modulo and power replacements on floats or arrays only raise TypeError or blow up, so
#: any test kills them, at the price of a test run each); of the comparisons the boundary
#: shift and the negation (< to <= and >=, == to !=, ...); of the unary operators deleting
#: -, ~ and not. Removing a decorator only drops @njit (same result, slower: equivalent by
#: design); the variable inserter/replacer make mostly nonsense names.
_KEEP_CMP = (
    "Lt_LtE|Lt_GtE|LtE_Lt|LtE_Gt|Gt_GtE|Gt_LtE|GtE_Gt|GtE_Lt|Eq_NotEq|NotEq_Eq|Is_IsNot|IsNot_Is"
)
EXCLUDE_OPERATORS = [
    r"core/ReplaceBinaryOperator_(?!(Add_Sub|Sub_Add|Mul_Div|Div_Mul)$)",
    rf"core/ReplaceComparisonOperator_(?!({_KEEP_CMP})$)",
    r"core/ReplaceUnaryOperator_(?!(Delete_USub|Delete_Invert|Delete_Not)$)",
    r"core/RemoveDecorator",
    r"core/VariableInserter",
    r"core/VariableReplacer",
]


@dataclass
class Target:
    """One module's run: which functions (None = the whole file) and which tests."""

    name: str
    module: str
    tests: list[str]
    #: "Qual.name" (the whole function) or "Qual.name:FROM..TO" (the lines of that function
    #: from the first containing FROM to the first containing TO).
    scope: list[str] | None = None
    #: Extra pytest arguments (e.g. -k) for the test command.
    pytest_args: list[str] = field(default_factory=list)


TARGETS = [
    Target(
        "ik",
        "src/urctl/kinematics/ik.py",
        ["tests/test_kinematics_ik.py", "tests/test_models.py"],
        # The closed form itself (ik_numpy, _singular_q6: ~300 mutants of formula
        # arithmetic, each caught by the FK-checked round trips) is left to `--full-ik`.
        # (_refine went with the calibrated solver's rewrite: kinematics/_calibrated.py)
        scope=["slot_branches", "_acos_branch", "_wrap", "_into_limits", "_check", "ik"],
    ),
    Target(
        "fast",
        "src/urctl/kinematics/_fast.py",
        ["tests/test_kinematics_ik.py"],
        scope=[
            # The FK-residual comparisons (its FK formulas, ~80 mutants that any round trip
            # kills at a recompilation each, are left out).
            "_residual_ok:if x * x + y * y + z * z >..if x * x + y * y + z * z >",
            "_residual_ok:return er <=..return er <=",
            # The joint-limit shift and the check's gate for one solution row.
            "_ik_pose:ok = True..sol[j] = np.nan",
            # The bad-pose status of a batch and of one pose.
            "ik:if np.any(status)..raise InvalidPoseError",
            "ik_single:if status..raise InvalidPoseError",
        ],
    ),
    Target(
        "safety",
        "src/urctl/control/safety.py",
        ["tests/test_control_safety.py"],
        scope=["table_clearance", "SafetyFilter.__init__", "SafetyFilter.filter", "check_goal"],
    ),
    Target(
        "loop",
        "src/urctl/control/loop.py",
        [
            "tests/test_control_safety.py",
            "tests/test_control_loop.py",
            "tests/test_backend_rtde.py",
        ],
        scope=[
            "Controller._build_safety",
            "Controller.check_goal",
            # the filtered command and how it is sent (the loop's safety-critical part)
            "Controller._run:q_safe = self.filter.filter..self._command(",
            "Controller._command",
        ],
    ),
    Target(
        "routes",
        "src/urctl/control/routes.py",
        ["tests/test_control_loop.py", "tests/test_backend_rtde.py"],
        # moved out of loop.py with the Router (issue 23)
        scope=["Router.native_joint_move"],
    ),
    Target(
        "rtde",
        "src/urctl/backends/rtde/robot.py",
        ["tests/test_backend_rtde.py"],
        scope=[
            "RtdeRobot._call",
            "RtdeRobot._usable",
            "RtdeRobot.stop",
            "RtdeRobot.move_joints:try:..raise",
        ],
    ),
    Target(
        # the fault handling RtdeRobot inherits (moved into the session with issue 23)
        "rtde-session",
        "src/urctl/backends/rtde/session.py",
        ["tests/test_backend_rtde.py"],
        scope=["RtdeSession._check_faults", "RtdeSession._raise_fault", "RtdeSession._stop_motion"],
    ),
    Target(
        "rtde-vec6",
        "src/urctl/backends/rtde/session.py",
        ["tests/test_backend_rtde.py"],
        scope=["RtdeSession._vec6"],
    ),
    Target(
        "rtde-status",
        "src/urctl/backends/rtde/status.py",
        ["tests/test_backend_rtde.py"],
        scope=["read_fault"],
    ),
    # The collision model and the planner (their survivors are not triaged yet).
    Target(
        "collision",
        "src/urctl/collision/checker.py",
        ["tests/test_collision_checker.py", "tests/test_collision_scene.py"],
    ),
    Target("planning", "src/urctl/planning/planner.py", ["tests/test_planning_planner.py"]),
    # The compiled kernels (numba recompiles each mutant: cosmic-ray writes it to disk).
    Target(
        "control-kernels",
        "src/urctl/control/_kernels.py",
        ["tests/test_control_safety.py"],
        scope=["_clip_scale"],
        pytest_args=["-k", "compiled"],
    ),
    Target(
        "rrt-grow",
        "src/urctl/planning/_rrt.py",
        ["tests/test_planning_planner.py"],
        scope=["_grow"],
        pytest_args=["-k", "bisection or wall or same_seed"],
    ),
    Target(
        "collision-advance",
        "src/urctl/collision/_advance.py",
        ["tests/test_collision_checker.py"],
        scope=["_edge", "_edge_in"],
    ),
]

#: The CI subset: small scopes with tests chosen to kill them fast (< 2 min in all). Every
#: mutant here is killed or listed as equivalent; a survivor fails CI.
CI_TARGETS = [
    Target(
        "ci-ik-check",
        "src/urctl/kinematics/ik.py",
        ["tests/test_kinematics_ik.py"],
        scope=["_check"],
        pytest_args=["-k", "check_removes"],
    ),
    Target(
        "ci-safety-filter",
        "src/urctl/control/safety.py",
        ["tests/test_control_safety.py"],
        scope=["SafetyFilter.filter:ratio = float(..q = q_prev + step"],
        pytest_args=["-k", "numpy and (scales_a_jump or passes_safe or at_the_limit)"],
    ),
    Target(
        "ci-rtde-call",
        "src/urctl/backends/rtde/robot.py",
        ["tests/test_backend_rtde.py"],
        scope=["RtdeRobot._call"],
        pytest_args=["-k", "ur_rtde"],
    ),
]


def _qualnames(tree: ast.Module) -> dict[str, ast.FunctionDef | ast.AsyncFunctionDef]:
    out: dict[str, ast.FunctionDef | ast.AsyncFunctionDef] = {}

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out.setdefault(prefix + child.name, child)
                walk(child, prefix + child.name + ".")
            elif isinstance(child, ast.ClassDef):
                walk(child, prefix + child.name + ".")
            elif isinstance(child, (ast.If, ast.Try)):
                walk(child, prefix)  # functions defined under `if _HAVE:`

    walk(tree, "")
    return out


def line_ranges(path: Path, scope: list[str]) -> list[str]:
    """cosmic-ray line-filter ranges ("a-b") for the scope entries of one file."""
    text = path.read_text()
    lines = text.splitlines()
    funcs = _qualnames(ast.parse(text))
    out = []
    for entry in scope:
        name, _, span = entry.partition(":")
        if name not in funcs:
            raise SystemExit(f"mutate: no function {name!r} in {path}")
        fn = funcs[name]
        start = fn.decorator_list[0].lineno if fn.decorator_list else fn.lineno
        end = fn.end_lineno or fn.lineno
        if span:
            a, _, b = span.partition("..")
            hits_a = [i for i in range(start, end + 1) if a.strip() in lines[i - 1]]
            if not hits_a:
                raise SystemExit(f"mutate: {a!r} not found in {name} of {path}")
            s = hits_a[0]
            hits_b = [i for i in range(s, end + 1) if b.strip() in lines[i - 1]]
            if not hits_b:
                raise SystemExit(f"mutate: {b!r} not found in {name} of {path}")
            start, end = s, hits_b[0]
        out.append(f"{start}-{end}")
    return out


def load_equivalents() -> set[tuple[str, str, str]]:
    """(module, original line, mutated line) rows of the table in equivalent.md (stripped)."""
    rows: set[tuple[str, str, str]] = set()
    if not EQUIVALENT_MD.exists():
        return rows
    for line in EQUIVALENT_MD.read_text().splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
        if len(cells) < 4 or not cells[0].startswith("src/"):
            continue
        module, code, mutant = (c.strip("`").replace("\\|", "|") for c in cells[:3])
        rows.add((module, code, mutant))
    return rows


def mutated_line(diff: str | None) -> str:
    """The first added line of a cosmic-ray diff, stripped."""
    for line in (diff or "").splitlines():
        if line.startswith("+") and not line.startswith("+++"):
            return line[1:].strip()
    return ""


def _toml_str(s: str) -> str:
    return json.dumps(s)


def write_config(work: Path, target: Target, tree: Path, timeout: float) -> Path:
    py = sys.executable
    tests = " ".join(target.tests)
    extra = " ".join(
        (f"'{a}'" if " " in a else a) for a in target.pytest_args
    )  # shlex-split by cosmic-ray
    cmd = f"{py} -m pytest -x -q -p no:cacheprovider {extra} {tests}"
    cfg = [
        "[cosmic-ray]",
        f"module-path = {_toml_str(target.module)}",
        f"timeout = {timeout:.0f}",
        "excluded-modules = []",
        f"test-command = {_toml_str(cmd)}",
        "",
        "[cosmic-ray.distributor]",
        'name = "local"',
        "",
        "[cosmic-ray.filters.operators-filter]",
        "exclude-operators = [" + ", ".join(_toml_str(e) for e in EXCLUDE_OPERATORS) + "]",
    ]
    if target.scope is not None:
        ranges = line_ranges(tree / target.module, target.scope)
        cfg += [
            "",
            "[cosmic-ray.filters.line-filter]",
            "lines = { "
            + _toml_str(target.module)
            + " = ["
            + ", ".join(map(_toml_str, ranges))
            + "] }",
        ]
    path = work / f"{target.name}.toml"
    path.write_text("\n".join(cfg) + "\n")
    return path


def run_target(target: Target, args: argparse.Namespace, equivalents: set) -> dict:
    work = Path(args.work)
    tree = work / f"tree-{target.name}"
    if not (Path(args.src_from) / target.module).exists():
        print(f"[{target.name}] {target.module} does not exist (yet): skipped", flush=True)
        return {"target": target.name, "module": target.module, "skipped": True}
    if tree.exists():
        shutil.rmtree(tree)
    tree.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".hypothesis")
    shutil.copytree(Path(args.src_from) / "src", tree / "src", ignore=ignore)
    shutil.copytree(Path(args.tests_from) / "tests", tree / "tests", ignore=ignore)
    if not (tree / "tests" / "conftest.py").read_text().count('"mutation"'):
        shutil.copy(ROOT / "tests" / "conftest.py", tree / "tests" / "conftest.py")
    shutil.copy(ROOT / "pyproject.toml", tree / "pyproject.toml")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree / "src")
    env["NUMBA_CACHE_DIR"] = str(work / f"numba-cache-{target.name}")
    env["HYPOTHESIS_PROFILE"] = "mutation"
    env.setdefault("MUJOCO_GL", "egl")
    tests = [t for t in target.tests if (tree / t).exists()]
    if not tests:
        print(f"[{target.name}] no tests: skipped", flush=True)
        return {"target": target.name, "module": target.module, "skipped": True}
    target = Target(target.name, target.module, tests, target.scope, target.pytest_args)
    # Baseline: the unmutated tests must pass (also warms the numba cache).
    t0 = time.monotonic()
    base = (
        subprocess.run([sys.executable, "-c", ""], capture_output=True, text=True)
        if args.count
        else subprocess.run(
            [
                sys.executable,
                "-m",
                "pytest",
                "-x",
                "-q",
                "-p",
                "no:cacheprovider",
                *target.pytest_args,
                *tests,
            ],
            cwd=tree,
            env=env,
            capture_output=True,
            text=True,
        )
    )
    baseline_s = time.monotonic() - t0
    if base.returncode not in (0, 5):
        print(base.stdout[-3000:], base.stderr[-2000:])
        raise SystemExit(f"[{target.name}] the baseline test run fails; fix the tests first")
    cfg = write_config(work, target, tree, timeout=max(60.0, 4.0 * baseline_s + 30.0))
    session = work / f"{target.name}.sqlite"
    if session.exists():
        session.unlink()
    cr = Path(sys.executable).parent
    run = lambda *a: subprocess.run([*a], cwd=tree, env=env, check=True)  # noqa: E731
    prev = Path(args.resume_survivors) if args.resume_survivors else None
    prev_src = prev / f"tree-{target.name}" / target.module if prev else None
    if prev and prev_src and prev_src.is_file() and (prev / f"{target.name}.sqlite").exists():
        same = prev_src.read_bytes() == (tree / target.module).read_bytes()
    else:
        same = False
    if same and prev:
        # Same module source as the earlier session: keep its killed mutants, rerun the rest.
        shutil.copy(prev / f"{target.name}.sqlite", session)
        from cosmic_ray.work_db import WorkDB, use_db
        from cosmic_ray.work_item import TestOutcome, WorkerOutcome

        with use_db(str(session), WorkDB.Mode.open) as db:
            again = [
                item.job_id
                for item, res in db.completed_work_items
                if res.worker_outcome != WorkerOutcome.SKIPPED
                and not (
                    res.worker_outcome == WorkerOutcome.NORMAL
                    and res.test_outcome == TestOutcome.KILLED
                )
            ]
        import sqlite3

        con = sqlite3.connect(session)
        con.executemany("DELETE FROM work_results WHERE job_id = ?", [(j,) for j in again])
        con.commit()
        con.close()
        print(f"[{target.name}] resuming {prev}: {len(again)} mutants to rerun", flush=True)
    else:
        run(str(cr / "cosmic-ray"), "init", str(cfg), str(session))
        run(str(cr / "cr-filter-operators"), str(session), str(cfg))
        if target.scope is not None:
            run(str(cr / "cr-filter-lines"), "--config", str(cfg), str(session))
    if args.count:
        from cosmic_ray.work_db import WorkDB, use_db

        with use_db(str(session), WorkDB.Mode.open) as db:
            n = sum(1 for _ in db.pending_work_items)
        print(f"[{target.name}] {n} mutants to run (baseline {baseline_s:.1f} s)", flush=True)
        return {"target": target.name, "module": target.module, "skipped": True}
    t1 = time.monotonic()
    run(str(cr / "cosmic-ray"), "exec", str(cfg), str(session))
    wall = time.monotonic() - t1
    return summarise(target, Path(args.src_from), session, equivalents, baseline_s, wall)


def summarise(
    target: Target, src: Path, session: Path, equivalents: set, baseline_s: float, wall: float
) -> dict:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    killed = survived = equivalent = incompetent = 0
    survivors = []
    src_cache: dict[str, list[str]] = {}
    with use_db(str(session), WorkDB.Mode.open) as db:
        for item, result in db.completed_work_items:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            m = item.mutations[0]
            mod = str(m.module_path)
            if mod not in src_cache:
                src_cache[mod] = (src / mod).read_text().splitlines()
            code = src_cache[mod][m.start_pos[0] - 1].strip()
            if result.worker_outcome != WorkerOutcome.NORMAL:
                incompetent += 1  # the mutant broke the import or the runner: not a survivor
                continue
            if result.test_outcome == TestOutcome.KILLED:
                killed += 1
            elif result.test_outcome == TestOutcome.INCOMPETENT:
                incompetent += 1
            elif (mod, code, mutated_line(result.diff)) in equivalents:
                equivalent += 1
            else:
                survived += 1
                survivors.append(
                    {
                        "module": mod,
                        "line": m.start_pos[0],
                        "col": m.start_pos[1],
                        "operator": m.operator_name,
                        "occurrence": m.occurrence,
                        "code": code,
                        "mutant": mutated_line(result.diff),
                    }
                )
    scored = killed + survived
    score = 100.0 * killed / scored if scored else 100.0
    out = {
        "target": target.name,
        "module": target.module,
        "mutants": killed + survived + equivalent + incompetent,
        "killed": killed,
        "survived": survived,
        "equivalent": equivalent,
        "incompetent": incompetent,
        "score_pct": round(score, 1),
        "baseline_s": round(baseline_s, 1),
        "wall_s": round(wall, 1),
        "survivors": survivors,
    }
    print(
        f"[{target.name}] {out['mutants']} mutants: {killed} killed, {survived} survived, "
        f"{equivalent} equivalent, {incompetent} incompetent; score {score:.1f} % "
        f"({wall:.0f} s)",
        flush=True,
    )
    for s in survivors:
        print(
            f"  SURVIVED {s['module']}:{s['line']} {s['operator']}: {s['code']}  ->  {s['mutant']}"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("targets", nargs="*", help="target names (default: all)")
    ap.add_argument("--ci", action="store_true", help="run the CI subset; exit 1 on a survivor")
    ap.add_argument("--tests-from", default=str(ROOT), help="checkout whose tests/ to use")
    ap.add_argument("--src-from", default=str(ROOT), help="checkout whose src/ to mutate")
    ap.add_argument("--work", default=str(ROOT / "build" / "mutate"), help="scratch directory")
    ap.add_argument(
        "--resume-survivors",
        metavar="WORK",
        help="an earlier run's scratch directory: for modules whose source is unchanged keep "
        "its killed mutants and rerun only the others (after adding tests)",
    )
    ap.add_argument(
        "--summarise", action="store_true", help="only score the sessions already in --work"
    )
    ap.add_argument("--json", help="write the summary here")
    ap.add_argument("--count", action="store_true", help="only count the mutants of each target")
    args = ap.parse_args(argv)
    pool = CI_TARGETS if args.ci else TARGETS
    by_name = {t.name: t for t in pool}
    chosen = [by_name[n] for n in args.targets if n in by_name] if args.targets else pool
    if args.targets and len(chosen) != len(args.targets):
        names = ", ".join(t.name for t in pool)
        raise SystemExit(f"mutate: unknown target in {args.targets}; choose from {names}")
    equivalents = load_equivalents()
    if args.summarise:
        work = Path(args.work)
        results = [
            summarise(t, Path(args.src_from), work / f"{t.name}.sqlite", equivalents, 0.0, 0.0)
            for t in chosen
            if (work / f"{t.name}.sqlite").exists()
        ]
    else:
        results = [run_target(t, args, equivalents) for t in chosen]
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    print("\ntarget      module                              killed/scored  score  equiv")
    for r in results:
        if r.get("skipped"):
            print(f"{r['target']:<11} {r['module']:<35} (skipped)")
            continue
        n = r["killed"] + r["survived"]
        print(
            f"{r['target']:<11} {r['module']:<35} {r['killed']:>5}/{n:<7} "
            f"{r['score_pct']:>5.1f} %  {r['equivalent']:>4}"
        )
    bad = sum(r.get("survived", 0) for r in results)
    if bad:
        print(f"\n{bad} mutant(s) survived: kill them with a test or list them in {EQUIVALENT_MD}")
    return 1 if (bad and args.ci) else 0


if __name__ == "__main__":
    sys.exit(main())
