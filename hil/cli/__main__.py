"""``python -m hil.cli``: the same as ``stickslip``."""

import sys

from hil.cli import main

sys.exit(main())
