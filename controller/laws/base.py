"""The control-law seam: what a law reads, what it returns, and the registry by name.

A law turns what the controller knows at one control period into a top-drive speed
target (eq. (6): Omega(t) = Omega0 + u(t)).  It reads (:class:`LawInputs`) the bit speed
and its derivative at t - tau (delay-compensated by the controller), the string-top
speed and surface torque, and the period; it returns (:class:`LawStep`) the target, the
feedback term u for the trace, whether a guard of the law overrode the feedback, and its
events.  Safety (measurement checks, fallback, saturation and the acceleration limit) is
not the law's job: :mod:`controller.safety` applies it to every target whatever the law.

The maths of a law is written once, as pure functions on two float arrays (``p`` the
parameters, ``s`` the state) in the subset of Python that numba compiles:
``update(p, s, z, zdot, v, tq, dt) -> target`` and ``engage(p, s, command, z, zdot, v, tq)``
(v the string-top speed, tq the surface torque) (bumpless start: the
first target equals ``command``).  The controller runs them interpreted through
:class:`KernelLaw`; the offline study loop (:mod:`hil.engines.fast_loop`) compiles the very
same functions.  State slot :data:`S_U` holds the last u and :data:`S_GUARD` is 1 while a
guard overrides the feedback.

A new law is one module with a :class:`KernelLaw` subclass and its ``@register``; nothing
else names it: the service config (``[law] mode``), ``stickslip simulate --controller``,
sweeps and scenarios all look it up in :data:`LAWS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple, TypeVar

import numpy as np

from rigkit.events import Event, EventKind
from rigkit.well import Well, default_well

S_U = 0
S_GUARD = 1
N_COMMON_STATE = 2
Vec = np.ndarray  # a law's parameter or state vector

UpdateKernel = Callable[[np.ndarray, np.ndarray, float, float, float, float, float], float]
EngageKernel = Callable[[np.ndarray, np.ndarray, float, float, float, float, float], None]


class LawInputs(NamedTuple):
    """What a law reads at one control period (SI units: rad/s, rad/s^2, N m, s)."""

    z: float  # bit speed at t - tau (+ the actuation lead)
    zdot: float  # its derivative at the same instant
    surface_speed: float  # string-top speed, now
    surface_torque: float  # torque between top drive and string, now
    dt: float  # time since the previous period


@dataclass(frozen=True)
class LawStep:
    target: float
    u: float
    guarded: bool
    events: tuple[str, ...] = ()


@dataclass(frozen=True)
class LawContext:
    """What every law may know besides its own tuning: the request, the drive's range and
    the well as the controller believes it to be (``tau``: its delay estimate; 0: the
    well's own), and the top drive as the rig engineer knows it.  Tuning rules are
    written in the well's quantities (zeta, c_a, the first
    torsional mode), so a user's well gets its own gains."""

    setpoint: float
    stick_threshold: float
    min_speed: float
    max_speed: float
    well: Well = field(default_factory=default_well)
    tau: float = 0.0
    sensing: str = "mwd"  # where z(t - tau) comes from: mwd, surface or fused
    drive_torque_limit: float = 0.0  # N m, the top drive's motor as known; 0: unknown
    drive_bandwidth: float = 0.0  # rad/s, its speed loop as known; 0: unknown

    @property
    def delay(self) -> float:
        return self.tau if self.tau > 0.0 else self.well.constants().tau


class KernelLaw:
    """A law whose maths is the pair of pure kernels ``update`` and ``engage``.

    Subclasses set ``name``, ``Tuning`` (a frozen dataclass of the law's own settings,
    read from the ``[law]`` table), ``STATE_SIZE``, ``pack`` (tuning and context to the
    parameter vector) and the two kernels as static methods.
    """

    name: ClassVar[str]
    Tuning: ClassVar[type[Any]]
    STATE_SIZE: ClassVar[int] = N_COMMON_STATE
    reads_bit_speed: ClassVar[bool] = True  # z, z'(t - tau) from the MWD link
    reads_surface: ClassVar[bool] = False  # string-top speed and surface torque

    def __init__(self, tuning: Any, context: LawContext):
        self.tuning = tuning
        self.context = context
        self.params = np.asarray(self.pack(tuning, context), dtype=float)
        self.state = np.zeros(self.STATE_SIZE)
        self._weight_on_bit_n = context.well.weight_on_bit_n  # the rig's reading, as told

    @staticmethod
    def pack(tuning: Any, context: LawContext) -> Sequence[float]:
        raise NotImplementedError

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        raise NotImplementedError

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        raise NotImplementedError

    def start(self, command: float, x: LawInputs) -> None:
        """Feedback begins (or resumes) with the top drive at ``command``: bumpless."""
        self.engage(
            self.params, self.state, command, x.z, x.zdot, x.surface_speed, x.surface_torque
        )

    def step(self, x: LawInputs) -> LawStep:
        was_guarded = self.state[S_GUARD] > 0.5
        target = self.update(self.params, self.state, *x)
        guarded = bool(self.state[S_GUARD] > 0.5)
        events = (
            (Event(self.guard_event(), EventKind.GUARD),) if guarded and not was_guarded else ()
        )
        return LawStep(float(target), float(self.state[S_U]), guarded, events)

    def guard_event(self) -> str:
        return f"{self.name}: guard engaged"

    def retarget(self, setpoint: float) -> None:
        """A new requested bit speed: the parameters packed again, the state kept, so the
        law carries on from where it is (the operator's ramp moves it in small steps)."""
        self.context = dataclasses.replace(self.context, setpoint=setpoint)
        self.params[:] = np.asarray(self.pack(self.tuning, self.context), dtype=float)

    def hold(self, command: float) -> None:
        """Feedback is not running and the top drive is at ``command`` (start-up, fallback)."""

    def fallback_speed(self) -> float:
        """The operator's speed when feedback is lost: by default the requested speed."""
        return self.context.setpoint

    @property
    def weight_on_bit_n(self) -> float:
        """The weight on bit the rig reads (the drawworks' hook load; the told well's
        until one is read)."""
        return self._weight_on_bit_n

    @weight_on_bit_n.setter
    def weight_on_bit_n(self, wob_n: float) -> None:
        if wob_n > 0.0 and wob_n != self._weight_on_bit_n:
            self.rescale_friction(wob_n / self._weight_on_bit_n)
            self._weight_on_bit_n = wob_n

    def rescale_friction(self, ratio: float) -> None:
        """The WOB read changed by ``ratio``: the bit's friction (4)-(5) scales with it;
        a law that measures friction rescales what it measured (by default: nothing)."""


L = TypeVar("L", bound=type[KernelLaw])
LAWS: dict[str, type[KernelLaw]] = {}


def register(cls: L) -> L:
    """Make a law selectable by its ``name`` everywhere a law is chosen."""
    if not dataclasses.is_dataclass(cls.Tuning):
        raise TypeError(f"law {cls.name!r}: Tuning must be a dataclass")
    LAWS[cls.name] = cls
    return cls


def law_class(name: str) -> type[KernelLaw]:
    try:
        return LAWS[name]
    except KeyError:
        raise ValueError(f"unknown law {name!r}; registered: {', '.join(sorted(LAWS))}") from None
