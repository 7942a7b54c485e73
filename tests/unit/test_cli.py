"""The command line documents itself: every command in the top-level help, every argument and
option with a help text, the exit codes, --version."""

import argparse

from fleet import __version__
from fleet.cli.main import build_parser, main


def subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            return dict(a.choices)
    return {}


def test_top_level_help_lists_every_command_and_the_exit_codes():
    p = build_parser()
    text = p.format_help()
    for name in subparsers(p):
        assert f"    {name}" in text, name
    assert {"run", "sim", "analyze", "recover", "reproduce", "router", "tracker", "agent", "validate"} <= set(subparsers(p))
    for code in ("0 ", "1 ", "2 ", "130"):
        assert f"  {code}" in text


def test_every_argument_and_option_has_help():
    missing = []
    for name, sp in subparsers(build_parser()).items():
        for a in sp._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            if not a.help:
                missing.append(f"{name} {'/'.join(a.option_strings) or a.dest}")
    assert missing == []


def test_version(capsys):
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert capsys.readouterr().out.strip() == f"fleet {__version__}"
