"""The rig kit: what every service of the rig stands on.

The well's description (:mod:`rigkit.well`), the wire protocol and its DBC and schema
(:mod:`rigkit.wire`), declared settings (:mod:`rigkit.settings`), the trace sink and its
layout (:mod:`rigkit.telemetry`), the transports and the MWD links (:mod:`rigkit.transport`),
the service plumbing (:mod:`rigkit.process`) and the rig's Zenoh router
(:mod:`rigkit.router`).  The controller and the plant emulator both stand on it and never
import each other.
"""
