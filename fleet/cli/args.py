"""Argument helpers shared by every entry point (fleet CLI, agents, tracker_sim)."""

from __future__ import annotations

import argparse


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    """The Zenoh flags every process accepts (as zenoh-python's examples/common)."""
    g = parser.add_argument_group("zenoh")
    g.add_argument("--connect", "-e", action="append", default=None, metavar="ENDPOINT",
                   help="router endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    g.add_argument("--listen", "-l", action="append", default=None, metavar="ENDPOINT",
                   help="endpoint to listen on (router), e.g. tcp/0.0.0.0:7447 (repeatable)")
    g.add_argument("--zenoh-config", default=None, metavar="FILE.json5",
                   help="a Zenoh config file; the flags above are applied on top of it")


def add_live_argument(s, more: str = "") -> None:
    s.add_argument("--live", nargs="?", const="", default=None, metavar="HOST:PORT",
                   help="serve the run to Foxglove over its WebSocket protocol while it goes "
                        "(default 127.0.0.1:8765; port 0 picks a free one)" + more)


def live_address(text: str | None):
    """--live's (host, port), or None without --live; a bad value is a ConfigError (exit 2)."""
    if text is None:
        return None
    from fleet.errors import ConfigError
    from fleet.view.live import parse_address

    try:
        return parse_address(text)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def add_set_argument(parser) -> None:
    parser.add_argument("--set", action="append", metavar="PATH=VALUE",
                        help="override one field of the experiment by dotted path, the value as YAML "
                             "(repeatable), e.g. --set safety.enabled=false --set criterion.allow_contact=true")
