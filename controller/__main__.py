"""``python -m controller``: the controller service."""

import sys

from controller.service import main

sys.exit(main())
