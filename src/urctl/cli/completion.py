"""``urctl completion bash|zsh``: a shell completion script generated from the argument parser.

The script is static (completing a word does not start Python): it is written from
``urctl``'s own parser when you run the command, so it lists exactly the subcommands and
options of the installed version. Install it once::

    urctl completion bash > ~/.local/share/bash-completion/completions/urctl   # bash
    echo 'source <(urctl completion zsh)' >> ~/.zshrc                          # zsh, after compinit

What it completes: subcommands; each subcommand's options; the values of options with a
fixed set (``--method``, ``--backend``, ``--model``, ``--tool``, ``--name``, ...); file
and folder names for options and arguments that take a path (``--task``, ``--scene``,
``--out``, ``--resume``, ``draw``'s image).
"""

from __future__ import annotations

import argparse
import re
import shlex
from dataclasses import dataclass, field

#: Shells ``urctl completion`` writes a script for.
SHELLS = ("bash", "zsh")

_FILE_METAVARS = re.compile(r"^(FILE|PATH)\b|\.(toml|json|svg|png|mp4)$", re.I)
_DIR_METAVARS = re.compile(r"^DIR$", re.I)
_FILE_POSITIONALS = ("image", "file", "path", "dir")


@dataclass
class CommandSpec:
    """What the completion script knows of one subcommand."""

    options: list[str] = field(default_factory=list)
    #: option -> the words its value completes to
    values: dict[str, list[str]] = field(default_factory=dict)
    #: options whose value is a file (``"f"``) or a folder (``"d"``)
    paths: dict[str, str] = field(default_factory=dict)
    #: words the positional arguments complete to (e.g. ``bash zsh``)
    positional_words: list[str] = field(default_factory=list)
    #: the positional arguments take file names
    positional_files: bool = False
    #: options taking a value with no fixed completion (numbers, poses): after them
    #: nothing is offered, so a TAB does not fill in an option name
    free_values: list[str] = field(default_factory=list)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "completion",
        help="print a bash or zsh completion script (see the README's Shell completion)",
        description="Print a shell completion script for urctl. bash: "
        "urctl completion bash > ~/.local/share/bash-completion/completions/urctl ; "
        "zsh: add  source <(urctl completion zsh)  to ~/.zshrc after compinit.",
    )
    p.add_argument("shell", choices=SHELLS, help="the shell to complete in: bash or zsh")
    p.set_defaults(func=cmd_completion)


def cmd_completion(args: argparse.Namespace) -> int:
    from urctl.cli.main import build_parser

    print(script(build_parser(), args.shell), end="")
    return 0


def _value_words(action: argparse.Action) -> list[str] | None:
    """The fixed words an option's value completes to, if it has a fixed set."""
    if action.choices is not None:
        return [str(c) for c in action.choices]
    if action.dest == "model":
        from urctl.models import MODEL_NAMES

        return list(MODEL_NAMES)
    if action.dest == "paper":
        from urctl.tasks.draw.paper import PAPER_SIZES_MM

        return [n for name in PAPER_SIZES_MM for n in (name, f"{name}-landscape")]
    mv = action.metavar
    if isinstance(mv, str) and "|" in mv and re.fullmatch(r"[a-z0-9_|-]+", mv):
        return mv.split("|")
    return None


def _path_kind(action: argparse.Action) -> str | None:
    mv = action.metavar if isinstance(action.metavar, str) else ""
    if _DIR_METAVARS.search(mv):
        return "d"
    if _FILE_METAVARS.search(mv):
        return "f"
    return None


def commands(parser: argparse.ArgumentParser) -> dict[str, CommandSpec]:
    """Each subcommand of ``parser`` (by name, in order) and what completes after it; the
    key ``""`` holds the top-level options."""
    top = CommandSpec()
    out: dict[str, CommandSpec] = {"": top}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sp in action.choices.items():
                out[name] = _spec(sp)
        else:
            top.options.extend(action.option_strings)
    return out


def _spec(p: argparse.ArgumentParser) -> CommandSpec:
    spec = CommandSpec()
    for a in p._actions:
        if not a.option_strings:
            if a.choices is not None:
                spec.positional_words.extend(str(c) for c in a.choices)
            elif any(k in a.dest for k in _FILE_POSITIONALS):
                spec.positional_files = True
            continue
        spec.options.extend(a.option_strings)
        if a.nargs == 0:
            continue
        words = _value_words(a)
        kind = _path_kind(a)
        for opt in a.option_strings:
            if words is not None:
                spec.values[opt] = words
            elif kind is not None:
                spec.paths[opt] = kind
            else:
                spec.free_values.append(opt)
    return spec


def _words(ws: list[str]) -> str:
    return shlex.quote(" ".join(ws))


def bash_script(parser: argparse.ArgumentParser) -> str:
    """A bash completion script (``complete -F _urctl urctl``) for ``parser``."""
    cmds = commands(parser)
    names = [n for n in cmds if n]
    cases: list[str] = []
    for name in names:
        spec = cmds[name]
        lines = [f"        {shlex.quote(name)})"]
        for opt, ws in spec.values.items():
            lines.append(
                f'            if [[ "$prev" == {shlex.quote(opt)} ]]; then '
                f'COMPREPLY=($(compgen -W {_words(ws)} -- "$cur")); return 0; fi'
            )
        for opt, kind in spec.paths.items():
            lines.append(
                f'            if [[ "$prev" == {shlex.quote(opt)} ]]; then '
                f"_urctl_paths {kind}; return 0; fi"
            )
        if spec.free_values:
            alts = "|".join(shlex.quote(o) for o in spec.free_values)
            lines.append(f'            case "$prev" in {alts}) return 0 ;; esac')
        lines.append(f"            opts={_words(spec.options)}")
        if spec.positional_words:
            lines.append(f"            words={_words(spec.positional_words)}")
        if spec.positional_files:
            lines.append("            files=1")
        lines.append("            ;;")
        cases.append("\n".join(lines))
    body = "\n".join(cases)
    return f"""# bash completion for urctl (generated by `urctl completion bash`; regenerate after upgrading)
_urctl_paths() {{
    compopt -o filenames 2>/dev/null
    if [[ "$1" == d ]]; then
        COMPREPLY=($(compgen -d -- "$cur"))
    else
        COMPREPLY=($(compgen -f -- "$cur"))
    fi
}}

_urctl() {{
    local cur prev cmd="" i opts="" words="" files=0
    cur="${{COMP_WORDS[COMP_CWORD]}}"
    prev="${{COMP_WORDS[COMP_CWORD-1]}}"
    if [[ "$prev" == "=" && $COMP_CWORD -ge 2 ]]; then
        prev="${{COMP_WORDS[COMP_CWORD-2]}}"
    fi
    [[ "$cur" == "=" ]] && cur=""
    for ((i = 1; i < COMP_CWORD; i++)); do
        case "${{COMP_WORDS[i]}}" in
            -*) ;;
            *) cmd="${{COMP_WORDS[i]}}"; break ;;
        esac
    done
    if [[ -z "$cmd" ]]; then
        if [[ "$cur" == -* ]]; then
            COMPREPLY=($(compgen -W {_words(cmds[""].options)} -- "$cur"))
        else
            COMPREPLY=($(compgen -W {_words(names)} -- "$cur"))
        fi
        return 0
    fi
    case "$cmd" in
{body}
        *) return 0 ;;
    esac
    if [[ "$cur" == -* ]]; then
        COMPREPLY=($(compgen -W "$opts" -- "$cur"))
    elif [[ -n "$words" ]]; then
        COMPREPLY=($(compgen -W "$words" -- "$cur"))
    elif [[ "$files" == 1 ]]; then
        _urctl_paths f
    fi
    return 0
}}
complete -F _urctl urctl
"""


def zsh_script(parser: argparse.ArgumentParser) -> str:
    """A zsh completion script: the bash one through zsh's ``bashcompinit``."""
    return (
        "# zsh completion for urctl (generated by `urctl completion zsh`); "
        "source it from ~/.zshrc after compinit\n"
        "autoload -U +X bashcompinit && bashcompinit\n" + bash_script(parser)
    )


def script(parser: argparse.ArgumentParser, shell: str) -> str:
    """The completion script of ``parser`` for ``shell`` (one of :data:`SHELLS`)."""
    from urctl.errors import InvalidInputError

    if shell == "bash":
        return bash_script(parser)
    if shell == "zsh":
        return zsh_script(parser)
    raise InvalidInputError(f"unknown shell {shell!r}; choose one of {', '.join(SHELLS)}")
