"""Calibration of the emulator from a recorded drilling log: read the log, clean it,
identify the well's friction, string and top from it, refine on the cycle statistics and
replay the identified well beside the log (``stickslip calibrate`` and ``replay``)."""
