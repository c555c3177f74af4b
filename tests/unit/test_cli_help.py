"""Every flag of every command says what it does and shows its default."""

from __future__ import annotations

import argparse
import re

from hil.cli import build_parser


def _parsers(parser, path=()):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from _parsers(child, (*path, name))


def test_every_flag_has_help_and_its_default_in_the_help():
    missing, hidden = [], []
    for path, parser in _parsers(build_parser()):
        text = parser.format_help()
        for action in parser._actions:
            if not action.option_strings or action.dest in ("help", "version"):
                continue
            flag = f"{' '.join(path)} {action.option_strings[-1]}"
            if not action.help:
                missing.append(flag)
            default = action.default
            if default is None or default is False or default == []:
                continue
            shown = str(default) if not isinstance(default, list) else str(default[0])
            if shown not in text:
                hidden.append(f"{flag} (default {default!r})")
    assert not missing, missing
    assert not hidden, hidden


def test_the_help_names_only_flags_its_command_has_and_prints_no_escapes():
    import re

    wrong = []
    for path, parser in _parsers(build_parser()):
        text = parser.format_help()
        if not path:
            continue  # the tool's description speaks of its commands' flags
        if "%%" in text:
            wrong.append(f"{' '.join(path)}: '%%' in its help")
        own = {flag for action in parser._actions for flag in action.option_strings}
        for named in set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", text)):
            if named not in own and named.rstrip("-") not in own:
                wrong.append(f"{' '.join(path)}: names {named}, which it lacks")
    assert not wrong, wrong


def test_every_command_and_flag_of_the_synopsis_in_docs_cli_md_exists():
    """docs/cli.md's synopsis names only commands the tool has and, for each, only its
    own flags; every command the tool has is in it."""
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "cli.md").read_text()
    block = doc.split("```sh\n", 1)[1].split("```", 1)[0]
    parsers = {path: parser for path, parser in _parsers(build_parser())}
    synopsis: dict[tuple[str, ...], str] = {}
    current: tuple[str, ...] = ()
    for line in block.splitlines():
        if line.startswith("$S "):
            words = line.split("#", 1)[0].split()[1:]
            current = tuple(w for w in _command_words(words))
            synopsis[current] = synopsis.get(current, "") + " " + " ".join(words)
        elif line.startswith(" ") and current:
            synopsis[current] += " " + line.split("#", 1)[0]
    wrong = []
    for path, text in synopsis.items():
        if path not in parsers:
            wrong.append(f"{' '.join(path)}: no such command")
            continue
        own = {flag for action in parsers[path]._actions for flag in action.option_strings}
        wrong += [
            f"{' '.join(path)}: {flag}, which it lacks"
            for flag in set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", text))
            if flag not in own
        ]
    leaves = {p for p, parser in parsers.items() if p and not _has_subcommands(parser)}
    wrong += [f"{' '.join(p)}: not in the synopsis" for p in sorted(leaves - set(synopsis))]
    assert not wrong, wrong


def _command_words(words):
    for word in words:
        if not re.fullmatch(r"[a-z][a-z-]*", word):
            return
        yield word


def _has_subcommands(parser) -> bool:
    return any(isinstance(a, argparse._SubParsersAction) for a in parser._actions)
