"""The engines that run a scenario in virtual time: ``compiled`` (the law inside the plant's
compiled loop) and ``runtime`` (both services in one process, in lockstep)."""
