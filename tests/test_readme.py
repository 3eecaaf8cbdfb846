"""The README's commands run as a new user would run them, with the output the README implies.

Every line starting with ``urctl`` in a fenced ``sh`` block of README.md is a test case, so
a command added to the README is picked up without touching this file. Each runs in a
fresh folder that looks like a clone of the repository (its top-level files linked in: the
README's TOML examples ship as ``examples/*.toml``, and :func:`test_the_toml_examples_are_the_shipped_files`
keeps them equal), and after the README command that writes a run folder another command needs
(``--out runs/smiley`` before ``draw --resume runs/smiley``). Every file a command reads ships
with the repository or is written by an earlier README line
(:func:`test_every_file_a_command_reads_ships_or_an_earlier_line_writes_it`).

How a command runs (see :func:`variants`):

- as written, when that is quick: no robot, no MuJoCo run (``fk``, ``ik``, ``plan``,
  ``--backend kinematic``, ``--plan-only``, ``--dry-run``, ``completion``, ...);
- a command that would run on the default backend (``sim`` when MuJoCo is installed) runs
  quickly with ``--backend kinematic`` added, and as written in the ``slow`` set;
  ``--video``, ``demo`` and whole ``pick-place``/``draw`` runs (:data:`HEAVY`) run as written
  in the ``slow`` set only, to keep the default run under a minute;
- a command that needs a robot (``--host``, ``--backend rtde``) runs against an address where
  nothing listens (``127.0.0.1``): it must fail within seconds with exit 3 and a message naming
  the address, never hang or crash;
- a command that serves until Ctrl-C (``view``, ``--keep-viewer``, or a README comment
  saying "until Ctrl-C") runs (the viewer on a free port, without a browser) until it
  prints "Ctrl-C to stop", then gets SIGINT and must exit 0.

A line with shell syntax (``|``, ``&``, ``;``) is reported as skipped, with the reason;
``urctl ... > FILE`` runs without the redirection. A README command that needs more (say, one talking to an emulator started by the README
line before it) needs a rule here: extend :func:`variants`.

The output check is a key line per subcommand (:data:`EXPECT`); a subcommand without one
must exit 0 and print something, and ``--json`` output must be one JSON document.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

#: Run urctl the way its console script does (``python -m urctl`` needs no __main__ this way).
_RUN_URCTL = "import sys; from urctl.cli.main import main; sys.argv[0] = 'urctl'; sys.exit(main())"

#: Key output per subcommand: a regular expression searched in stdout + stderr of a
#: successful run (``--json`` runs are checked as JSON instead).
EXPECT: dict[str, str] = {
    "fk": r"tool0 in base at q = ",
    "ik": r"policy's pick",
    "move": r"converged\s+.*yes",
    "pick-place": r"(?m)^success",
    "draw": r"planned \d+ strokes.*fits the workspace|done: (\d+)/\1 strokes|already drawn",
    "plan": r"path: (direct|planned)",
    "view": r"http://127\.0\.0\.1:\d+",
    "completion": r"complete -F _urctl urctl",
    "pose": r"tcp_pose",
    "models": r"(?m)^\W*ur5\b",
}
#: What a serving command prints once it only serves (then it gets SIGINT).
_SERVING = re.compile(r"Ctrl-C to (stop|quit)", re.I)
#: What a robot command run against nothing must say (stderr) and its exit code.
NO_ROBOT_EXIT = 3
NO_ROBOT_HOST = "127.0.0.1"
#: Subcommands whose runs take seconds even on the kinematic backend: run as written, in the
#: slow set only (their --plan-only and --dry-run forms stay quick).
HEAVY = {"pick-place", "draw"}
#: Quick runs; a slow one (the simulator, videos, the demo) gets the slow bound.
FAST_TIMEOUT_S = 120
SLOW_TIMEOUT_S = 900


@dataclass(frozen=True)
class Command:
    """One ``urctl`` line of the README."""

    lineno: int
    text: str
    argv: tuple[str, ...]
    comment: str = ""

    @property
    def sub(self) -> str:
        return next((a for a in self.argv[1:] if not a.startswith("-")), "")


@dataclass(frozen=True)
class Variant:
    """How one README command is run by this test."""

    command: Command
    argv: tuple[str, ...]
    kind: str  # "run", "robot" (against nothing), "serve" (until SIGINT) or "skip"
    slow: bool = False
    why: str = ""
    extra: tuple[str, ...] = field(default=())


def readme_commands(text: str | None = None) -> list[Command]:
    """The ``urctl`` lines of the README's ``sh`` blocks, with their line numbers."""
    text = README.read_text(encoding="utf-8") if text is None else text
    out: list[Command] = []
    in_sh = False
    for i, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if s.startswith("```"):
            in_sh = not in_sh and s[3:].strip() in ("sh", "bash", "console", "shell")
            continue
        if not in_sh or not s.startswith("urctl "):
            continue
        lex = shlex.shlex(s, posix=True, punctuation_chars="|&;<>")
        lex.whitespace_split = True
        lex.commenters = "#"
        tokens = list(lex)
        comment = s.split("#", 1)[1].strip() if "  #" in s or " # " in s else ""
        if ">" in tokens:  # `urctl completion bash > FILE`: the output is checked instead
            tokens = tokens[: tokens.index(">")]
        out.append(Command(i, s, tuple(tokens), comment))
    return out


def toml_files(text: str | None = None) -> dict[str, str]:
    """The README's TOML examples whose first comment line names a file
    (``# examples/wall.toml``)."""
    text = README.read_text(encoding="utf-8") if text is None else text
    files = {}
    for m in re.finditer(r"^[ \t]*```toml\n(.*?)^[ \t]*```", text, flags=re.S | re.M):
        body = "\n".join(ln.strip() for ln in m.group(1).splitlines()) + "\n"
        name = re.match(r"#\s*([\w./-]+\.toml)\b", body)
        if name:
            files[name.group(1)] = body
    return files


def _options(sub: str) -> set[str]:
    from urctl.cli.main import build_parser

    parser = build_parser()
    for a in parser._actions:
        if hasattr(a, "choices") and isinstance(a.choices, dict) and sub in a.choices:
            return {o for act in a.choices[sub]._actions for o in act.option_strings}
    return set()


def _value(argv: tuple[str, ...], opt: str) -> str | None:
    for i, a in enumerate(argv):
        if a == opt and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith(opt + "="):
            return a.split("=", 1)[1]
    return None


def _replace_value(argv: tuple[str, ...], opt: str, value: str) -> tuple[str, ...]:
    out = list(argv)
    for i, a in enumerate(out):
        if a == opt and i + 1 < len(out):
            out[i + 1] = value
        elif a.startswith(opt + "="):
            out[i] = f"{opt}={value}"
    return tuple(out)


def variants(cmd: Command) -> list[Variant]:
    """The runs of ``cmd`` this test makes (see the module docstring)."""
    argv = cmd.argv
    if set(argv) & {"|", "&", ";", "<", "&&", "||"}:
        return [Variant(cmd, argv, "skip", why="pipes, & or ; need a shell: not run here")]
    backend = _value(argv, "--backend")
    if _value(argv, "--host") is not None or backend == "rtde":
        return [
            Variant(
                cmd,
                _replace_value(argv, "--host", NO_ROBOT_HOST),
                "robot",
                why=f"needs a robot: run against {NO_ROBOT_HOST}, where nothing listens",
            )
        ]
    serve = cmd.sub == "view" or "--keep-viewer" in argv or "until Ctrl-C" in cmd.comment
    kind = "serve" if serve else "run"
    opts = _options(cmd.sub)
    quick = (
        "--backend" not in opts
        or backend == "kinematic"
        or "--plan-only" in argv
        or "--dry-run" in argv
        or "--resume" in argv  # the backend of the run it resumes
    )
    if cmd.sub == "demo" or "--video" in argv:
        why = "the simulator's video / the whole demo take minutes"
        slow_argv = (*argv, "--no-video") if cmd.sub == "demo" else argv
        if cmd.sub == "demo":
            why += "; run without its videos (tests/test_sim_video.py covers recording)"
        return [Variant(cmd, slow_argv, kind, slow=True, why=why)]
    if cmd.sub in HEAVY and not ("--plan-only" in argv or "--dry-run" in argv):
        return [Variant(cmd, argv, kind, slow=True, why=f"a whole {cmd.sub} run takes 5-40 s")]
    if quick:
        return [Variant(cmd, argv, kind)]
    return [
        Variant(
            cmd, (*argv, "--backend", "kinematic"), kind, why="quick twin on the kinematic backend"
        ),
        Variant(cmd, argv, kind, slow=True, why="as written, on the default (sim) backend"),
    ]


def _all_variants() -> list[Variant]:
    return [v for c in readme_commands() for v in variants(c)]


def _id(v: Variant) -> str:
    return f"L{v.command.lineno}-{' '.join(v.command.argv[1:3])}"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def clone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder that looks like a fresh clone: the repository's top-level entries linked in
    (runs/, build/ and caches left out); nothing is written into it beforehand."""
    d = tmp_path_factory.mktemp("clone")
    skip = {".git", ".venv", "runs", "build", ".pytest_cache", ".mypy_cache", ".ruff_cache"}
    for p in ROOT.iterdir():
        if p.name not in skip and not p.name.endswith(".egg-info"):
            (d / p.name).symlink_to(p)
    return d


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    env.setdefault("MUJOCO_GL", "egl")
    env.pop("URCTL_DEBUG", None)
    return env


def _run(argv: tuple[str, ...], cwd: Path, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", _RUN_URCTL, *argv[1:]],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def _ensure_inputs(v: Variant, clone: Path) -> None:
    """Run first the README command that writes a run folder ``v`` reads (``--out DIR``)."""
    for tok in v.argv:
        if not tok.startswith("runs/") or (clone / tok).exists():
            continue
        for other in readme_commands():
            if _value(other.argv, "--out") == tok:
                first = variants(other)[0]
                out = _run(first.argv, clone, SLOW_TIMEOUT_S if first.slow else FAST_TIMEOUT_S)
                assert out.returncode == 0, f"README:{other.lineno} (needed first): {out.stderr}"


def _serve(argv: tuple[str, ...], cwd: Path) -> tuple[int, str, str]:
    """Run a serving command until it prints its URL, then Ctrl-C it: (exit, stdout, stderr)."""
    port = str(_free_port())
    extra: tuple[str, ...] = ()
    if argv[1] == "view":
        extra = ("--port", port, "--no-browser")
    elif "--keep-viewer" in argv or "--viewer" in argv:
        extra = ("--viewer-port", port, "--no-browser")
    proc = subprocess.Popen(
        [sys.executable, "-c", _RUN_URCTL, *argv[1:], *extra],
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stderr is not None
    err: list[str] = []
    deadline = time.monotonic() + FAST_TIMEOUT_S
    try:
        for line in proc.stderr:  # blocks until a line or EOF
            err.append(line)
            # `view` and a kept run viewer say "(Ctrl-C to stop)" once they only serve
            if _SERVING.search(line):
                break
            if time.monotonic() > deadline:
                break
        proc.send_signal(signal.SIGINT)
        out, rest = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, "".join(err) + rest


def _check(v: Variant, code: int, out: str, err: str) -> None:
    where = f"README:{v.command.lineno}: {v.command.text}"
    if v.kind == "robot":
        assert code == NO_ROBOT_EXIT, f"{where}\nexit {code}\n{err}"
        assert NO_ROBOT_HOST in err, f"{where}: the error does not name the address:\n{err}"
        assert "Traceback" not in err, f"{where}\n{err}"
        assert len(err.strip().splitlines()) <= 3, f"{where}: not a short error:\n{err}"
        return
    # `view` only serves, so the test's Ctrl-C ends it: 130, as the README's exit codes say (a
    # kept run viewer has finished its run and exits 0).
    want = 130 if v.command.sub == "view" else 0
    assert code == want, f"{where}\nexit {code}\nstdout:\n{out[-2000:]}\nstderr:\n{err[-2000:]}"
    if "--json" in v.argv:
        doc = json.loads(out)  # only JSON on stdout
        assert isinstance(doc, dict) and "error" not in doc, f"{where}\n{out[:500]}"
        if v.command.sub == "move":
            assert doc["converged"] is True, where
        return
    # a plan written as a program (--urscript) says what it wrote instead of running it
    key = r"wrote \S+\.script" if "--urscript" in v.argv else EXPECT.get(v.command.sub)
    if key is not None:
        assert re.search(key, out + err), f"{where}: no line matching {key!r} in:\n{out[-2000:]}"
    else:
        assert out.strip(), f"{where}: printed nothing"


def _params(slow: bool) -> Iterator[object]:
    for v in _all_variants():
        if v.slow == slow:
            marks = [pytest.mark.slow] if slow else []
            yield pytest.param(v, id=_id(v), marks=marks)


@pytest.mark.parametrize("v", list(_params(slow=False)))
def test_readme_command(v: Variant, clone: Path) -> None:
    _run_variant(v, clone)


@pytest.mark.parametrize("v", list(_params(slow=True)))
def test_readme_command_on_the_simulator(v: Variant, clone: Path) -> None:
    pytest.importorskip("mujoco")
    _run_variant(v, clone)


def _run_variant(v: Variant, clone: Path) -> None:
    if v.kind == "skip":
        pytest.skip(f"README:{v.command.lineno}: {v.why}")
    if v.kind == "serve":
        pytest.importorskip("viser")
    _ensure_inputs(v, clone)
    if v.kind == "serve":
        code, out, err = _serve(v.argv, clone)
    else:
        res = _run(v.argv, clone, SLOW_TIMEOUT_S if v.slow else FAST_TIMEOUT_S)
        code, out, err = res.returncode, res.stdout, res.stderr
    _check(v, code, out, err)


# ---------------------------------------------------------------- the extraction itself


def test_readme_has_commands_and_each_is_run() -> None:
    cmds = readme_commands()
    subs = {c.sub for c in cmds}
    assert {"fk", "ik", "move", "pick-place", "draw", "plan", "view", "teach", "demo"} <= subs
    runs = _all_variants()
    assert {v.command for v in runs} == set(cmds)  # nothing extracted is left out


def test_extraction_reads_sh_blocks_only_and_strips_comments() -> None:
    text = (
        "```sh\nurctl fk 0 0 0 0 0 0   # a comment\nmake test\n```\n"
        "```text\nurctl fk [--json]\n```\n"
        "```sh\nurctl completion bash > ~/x\n```\n"
        "```toml\n# wall.toml\n[[obstacles]]\n```\n"
    )
    cmds = readme_commands(text)
    assert [c.argv for c in cmds] == [
        ("urctl", "fk", "0", "0", "0", "0", "0", "0"),
        ("urctl", "completion", "bash"),
    ]
    assert cmds[0].lineno == 2
    assert toml_files(text) == {"wall.toml": "# wall.toml\n[[obstacles]]\n"}
    named = "```toml\n# examples/wall.toml\n[[obstacles]]\n```\n"
    assert list(toml_files(named)) == ["examples/wall.toml"]


def test_variants_classify_backend_robot_and_serving_commands() -> None:
    def v(line: str) -> list[tuple[str, bool, tuple[str, ...]]]:
        c = Command(1, line, tuple(shlex.split(line)))
        return [(x.kind, x.slow, x.argv[len(c.argv) :]) for x in variants(c)]

    assert v("urctl fk 0 0 0 0 0 0") == [("run", False, ())]
    assert v("urctl move --to=-0.4,0.3,0.2,3.14,0,0") == [
        ("run", False, ("--backend", "kinematic")),
        ("run", True, ()),
    ]
    assert v("urctl move --to=-0.4,0.3,0.2,3.14,0,0 --backend kinematic") == [("run", False, ())]
    assert v("urctl move --to=1,0,0,0,0,0 --backend rtde --host 10.0.0.2")[0][0] == "robot"
    assert v("urctl teach --host 192.168.1.10 --save t.toml --name start")[0][0] == "robot"
    assert v("urctl view --no-browser") == [("serve", False, ())]
    assert v("urctl demo") == [("run", True, ("--no-video",))]
    assert v("urctl controller & sleep 1")[0][0] == "skip"
    assert v("urctl pick-place --task task.toml") == [("run", True, ())]
    assert v("urctl draw x.png --plan-only") == [("run", False, ())]
    assert v("urctl move --to=-0.4,0.3,0.2,3.14,0,0 --keep-viewer")[0][0] == "serve"


def test_the_toml_examples_are_the_shipped_files() -> None:
    """Each named TOML example of the README is a file of the repository, word for word
    (its comments included), so the README's commands can read it as they are written."""
    files = toml_files()
    assert set(files) == {"examples/task.toml", "examples/wall.toml"}
    for name, body in files.items():
        shipped = (ROOT / name).read_text(encoding="utf-8")
        assert [ln.strip() for ln in shipped.splitlines()] == body.splitlines(), name


#: Options whose value is a file or folder a command reads, and those it writes.
READS = ("--task", "--scene", "--calibration", "--resume", "--from-conf", "--paper-file")
WRITES = ("--save", "--strokes-out", "--svg-out", "--out", "--urscript", "--json-out")


def _reads(cmd: Command) -> list[str]:
    """The files and folders ``cmd`` reads: its reading options' values, and the image of
    ``draw`` and the task or plan file of ``export`` (their first positional argument)."""
    out = [v for o in READS if (v := _value(cmd.argv, o)) is not None]
    if cmd.sub in ("draw", "export"):
        args = list(cmd.argv[2:])
        i = 0
        while i < len(args):
            a = args[i]
            if a.startswith("-"):
                # an option with a value (not a flag) skips it; "--x=v" carries its own
                flag = "=" in a or a in _flags(cmd.sub)
                i += 1 if flag else 2
                continue
            out.append(a)
            break
    return out


def _flags(sub: str) -> set[str]:
    """The options of ``sub`` that take no value."""
    from urctl.cli.main import build_parser

    parser = build_parser()
    for a in parser._actions:
        if hasattr(a, "choices") and isinstance(a.choices, dict) and sub in a.choices:
            return {
                o for act in a.choices[sub]._actions if act.nargs == 0 for o in act.option_strings
            }
    return set()


def test_every_file_a_command_reads_ships_or_an_earlier_line_writes_it() -> None:
    """ "Each line runs as written from a clone": every input a README command names is in
    the repository, or an earlier README line writes it (issue 24)."""
    made: set[str] = set()
    missing = []
    for cmd in readme_commands():
        for path in _reads(cmd):
            if not ((ROOT / path).exists() or path in made):
                missing.append(f"README line {cmd.lineno}: {path}")
        made.update(v for o in WRITES if (v := _value(cmd.argv, o)) is not None)
    assert not missing, missing


def test_the_input_check_sees_a_missing_file() -> None:
    """The check above finds what it is for: a task file nobody ships or writes."""
    cmd = Command(1, "", ("urctl", "pick-place", "--task", "nowhere.toml"))
    assert _reads(cmd) == ["nowhere.toml"]
    draw = Command(2, "", ("urctl", "draw", "--paper", "a4", "--plan-only", "pic.png"))
    assert _reads(draw) == ["pic.png"]
    assert not (ROOT / "nowhere.toml").exists() and not (ROOT / "pic.png").exists()


def _served_sim_block() -> list[Command]:
    """The README's walkthrough of a served simulation: the ``urctl controller ... &`` line
    and the commands after it in the same block."""
    cmds = readme_commands()
    start = next(
        i
        for i, c in enumerate(cmds)
        if c.sub == "controller"
        and "--backend" in c.argv
        and "&" in c.argv
        and _value(c.argv, "--backend") == "sim"
    )
    block = [cmds[start]]
    for c in cmds[start + 1 :]:
        if c.lineno != block[-1].lineno + 1:
            break
        block.append(c)
    return block


@pytest.mark.slow
def test_the_served_simulation_keeps_its_pose(clone: Path) -> None:
    """The README's served simulation keeps the arm where the last command left it: after
    its two ``move --by 0,0,-0.05`` lines the TCP is 10 cm below home (issue 24: "a
    simulated robot that keeps its pose between commands"). The lines run as written but on
    an address of their own (parallel tests may serve on the README's)."""
    block = _served_sim_block()
    assert [c.sub for c in block] == ["controller", "move", "move", "pose"]
    readme_host = _value(block[0].argv, "--host")
    host = f"127.{os.getpid() % 200 + 20}.{time.time_ns() % 200 + 20}.3"
    server_argv = tuple(a.replace(readme_host, host) for a in block[0].argv if a != "&")
    env = _env()
    server = subprocess.Popen(
        [sys.executable, "-c", _RUN_URCTL, *server_argv[1:]],
        cwd=clone,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        first = server.stdout.readline() if server.stdout else ""
        assert host in first, first
        zs = []
        for c in [block[3], *block[1:]]:  # the pose at home first, then the README's order
            argv = tuple(a.replace(readme_host, host) for a in c.argv)
            res = _run(argv, clone, FAST_TIMEOUT_S)
            assert res.returncode == 0, res.stdout + res.stderr
            if c.sub == "pose":
                m = re.search(
                    r"tcp_pose \(m, rad\)\s*=\s*([-\d.]+),([-\d.]+),([-\d.]+)", res.stdout
                )
                assert m, res.stdout
                zs.append(float(m.group(3)))
        # 10 cm lower, within the moves' 0.1 mm tolerance and the reading's 1e-6 m rounding
        assert zs[1] == pytest.approx(zs[0] - 0.10, abs=2e-4), zs
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
