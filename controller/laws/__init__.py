"""Control laws by name (:data:`LAWS`); see :mod:`controller.laws.base` for the seam."""

from controller.laws import paper, paper_pi, product, softspeed, softtorque, stiff, ztorque
from controller.laws.base import (
    LAWS,
    KernelLaw,
    LawContext,
    LawInputs,
    LawStep,
    law_class,
    register,
)

__all__ = [
    "LAWS",
    "KernelLaw",
    "LawContext",
    "LawInputs",
    "LawStep",
    "law_class",
    "paper",
    "paper_pi",
    "product",
    "register",
    "softspeed",
    "softtorque",
    "stiff",
    "ztorque",
]
