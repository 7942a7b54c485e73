"""python -m tracker_sim: the tracker emulator process (same as `fleet tracker`)."""

import sys

from fleet.cli.main import main

sys.exit(main(["tracker", *sys.argv[1:]]))
