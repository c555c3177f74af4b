"""``python -m hil``: the ``stickslip`` tool CLI."""

import sys

from hil.cli import main

sys.exit(main())
