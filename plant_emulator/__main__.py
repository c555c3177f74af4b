"""``python -m plant_emulator``: the plant-emulator service."""

import sys

from plant_emulator.service import main

sys.exit(main())
