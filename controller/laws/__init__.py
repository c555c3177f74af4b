"""Control laws by name (:data:`LAWS`); see :mod:`controller.laws.base` for the seam."""

from controller.laws import paper, product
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
    "product",
    "register",
]
