"""``urctl completion bash|zsh``: the generated script completes subcommands, options and values.

The bash script is run in a real bash (``bash --norc``) with ``COMP_WORDS``/``COMP_CWORD`` set as
readline sets them, and ``COMPREPLY`` is read back.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess

import pytest

from urctl.cli import completion
from urctl.cli.main import build_parser

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def _parser() -> argparse.ArgumentParser:
    """urctl's parser with the completion subcommand (registered by main once wired there)."""
    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    if "completion" not in sub.choices:
        completion.register(sub)
    return p


def _complete(words: list[str], tmp_path=None) -> list[str]:
    """COMPREPLY of the bash script for the command line ``words`` (the last one is being typed)."""
    script = completion.script(_parser(), "bash")
    arr = " ".join("'" + w.replace("'", "'\\''") + "'" for w in words)
    prog = (
        f"{script}\nCOMP_WORDS=({arr}); COMP_CWORD={len(words) - 1}; _urctl; "
        'printf "%s\\n" "${COMPREPLY[@]}"'
    )
    out = subprocess.run(
        ["bash", "--norc", "--noprofile", "-c", prog],
        capture_output=True,
        text=True,
        timeout=10,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    return [ln for ln in out.stdout.splitlines() if ln]


def test_bash_script_is_valid_bash() -> None:
    out = subprocess.run(
        ["bash", "-n"], input=completion.script(_parser(), "bash"), capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr


def test_bash_completes_a_subcommand() -> None:
    assert _complete(["urctl", "pi"]) == ["pick-place"]
    assert {"fk", "ik", "move", "draw", "view", "completion"} <= set(_complete(["urctl", ""]))


def test_bash_completes_options_and_their_values() -> None:
    assert _complete(["urctl", "move", "--meth"]) == ["--method"]
    assert _complete(["urctl", "move", "--method", ""]) == ["ik", "rr", "tj", "dls"]
    assert _complete(["urctl", "draw", "x.png", "--method", "d"]) == ["dls"]  # draw: ik|rr|dls
    assert _complete(["urctl", "fk", "--model", "ur1"]) == ["ur10", "ur10e", "ur16e"]
    assert _complete(["urctl", "pick-place", "--backend", "k"]) == ["kinematic"]
    assert _complete(["urctl", "completion", ""]) == ["bash", "zsh"]
    assert _complete(["urctl", "draw", "x.png", "--paper", "a4"]) == ["a4", "a4-landscape"]
    # --opt=value: bash splits at '=' (COMP_WORDBREAKS)
    assert _complete(["urctl", "move", "--backend", "=", "si"]) == ["sim"]


def test_bash_offers_nothing_after_an_option_that_takes_a_number() -> None:
    assert _complete(["urctl", "move", "--speed", ""]) == []


def test_bash_completes_file_names_for_paths(tmp_path) -> None:
    (tmp_path / "task.toml").write_text("")
    (tmp_path / "tiger.svg").write_text("")
    assert _complete(["urctl", "pick-place", "--task", "ta"], tmp_path) == ["task.toml"]
    assert _complete(["urctl", "draw", "ti"], tmp_path) == ["tiger.svg"]


def test_zsh_script_wraps_the_bash_one() -> None:
    text = completion.script(_parser(), "zsh")
    assert "bashcompinit" in text
    assert "complete -F _urctl urctl" in text


def test_completion_command_prints_the_script(capsys: pytest.CaptureFixture[str]) -> None:
    completion.cmd_completion(argparse.Namespace(shell="bash"))
    assert "complete -F _urctl urctl" in capsys.readouterr().out


@pytest.mark.skipif(shutil.which("zsh") is None, reason="needs zsh")
def test_zsh_script_registers_and_completes_through_bashcompinit(tmp_path) -> None:
    """In zsh (compinit, then the script sourced) urctl is completed by the script's function.

    zsh's own completion filters candidates by what was typed, so its ``compgen -W`` gives
    every word; the values offered after each option are what is checked here."""
    script = tmp_path / "urctl.zsh"
    script.write_text(completion.script(_parser(), "zsh"))
    prog = (
        f"autoload -U compinit; compinit -u -D; source {script}; "
        'print -r -- "comps: $_comps[urctl]"; '
        't() { emulate -L sh; COMP_WORDS=("$@"); COMP_CWORD=$(( $# - 1 )); _urctl; '
        'print -r -- "${COMPREPLY[*]}"; }; '
        't urctl ""; t urctl move --method ""; t urctl fk --model ""'
    )
    out = subprocess.run(
        ["zsh", "-f", "-c", prog],
        capture_output=True,
        text=True,
        timeout=20,
        env={"HOME": str(tmp_path), "PATH": "/usr/bin:/bin"},
    )
    assert out.returncode == 0, out.stderr
    comps, subs, methods, models = out.stdout.splitlines()
    assert comps == "comps: _bash_complete -F _urctl"
    assert {"move", "pick-place", "completion"} <= set(subs.split())
    assert methods.split() == ["ik", "rr", "tj", "dls"]
    assert "ur5e" in models.split()
