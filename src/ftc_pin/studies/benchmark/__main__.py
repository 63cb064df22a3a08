"""``python -m ftc_pin.studies.benchmark tune|benchmark ...`` (also ``ftc-pin tune|benchmark``)."""

import sys

from .command import main

sys.exit(main())
