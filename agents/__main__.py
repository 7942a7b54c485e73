"""python -m agents --run RUN --id ID --credentials FILE --connect ENDPOINT (same as `fleet agent`)."""

import sys

from fleet.cli.main import main

sys.exit(main(["agent", *sys.argv[1:]]))
