"""python -m fleet.run.recorder: the recorder process (fleet.run.recorder.process)."""

import sys

from fleet.run.recorder.process import main

sys.exit(main())
