"""The command line: ``fleet`` and its sub-commands (main), the networked ones (net, run) and
the Zenoh flags every entry point shares (args)."""
