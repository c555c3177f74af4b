"""Every flag of every command says what it does and shows its default."""

from __future__ import annotations

import argparse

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
