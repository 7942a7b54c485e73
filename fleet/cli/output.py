"""What the commands print: a summary as JSON, or as its lines under a header."""

from __future__ import annotations

import json


def show_summary(summary: dict, as_json: bool, header: str, extra=()) -> None:
    """A summary as JSON, or as a header line, the summary's lines and any extra lines."""
    from fleet.analysis.summary import format_summary

    if as_json:
        print(json.dumps(summary, indent=2))
        return
    print(header)
    print(format_summary(summary))
    for line in extra:
        print(line)
