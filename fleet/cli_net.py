"""Sub-commands that talk to the network or read recordings (filled in by later parts)."""

from __future__ import annotations


def add_commands(sub) -> None:
    """Register the networked sub-commands on the fleet parser."""
