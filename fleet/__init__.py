"""fleet: vision-based distributed formation control of unicycle robots over Zenoh."""

__version__ = "0.2.4"
