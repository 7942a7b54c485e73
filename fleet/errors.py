"""Exceptions of fleet.

    FleetError                 base of everything fleet raises on purpose
    +-- ConfigError            a YAML experiment is invalid (names file and field)
    +-- MessageError           a payload on the bus cannot be decoded (dropped, counted)
    +-- BadKeyError              a key expression does not parse as a fleet key
    +-- StartupError           a process or token did not come up before its deadline
    +-- RecordingError         an MCAP file cannot be read or recovered

The CLI turns ConfigError and StartupError into one line on stderr and exit code 2.
"""


class FleetError(Exception):
    """Base class of all deliberate fleet errors."""


class ConfigError(FleetError):
    """An experiment configuration is invalid; the message names the file and the field."""


class MessageError(FleetError):
    """A wire payload is malformed (bad JSON, unknown field, non-finite float)."""


class BadKeyError(FleetError):
    """A key expression is not a fleet key (or carries an invalid robot id)."""


class StartupError(FleetError):
    """Something did not come up before its deadline."""


class RecordingError(FleetError):
    """An MCAP recording is unreadable or lacks the contract's records."""
