"""Elementary functions that run on floats, NumPy arrays and CasADi symbols alike."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import casadi as ca
import numpy as np

_CASADI = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*xs: Any) -> bool:
    """True if any argument is a CasADi SX or MX expression."""
    return any(isinstance(x, (ca.SX, ca.MX)) for x in xs)


def sqrt(x: Any) -> Any:
    """Square root of a float (``math.sqrt``) or a CasADi expression (``casadi.sqrt``)."""
    return ca.sqrt(x) if is_symbolic(x) else math.sqrt(x)


def has_symbols(obj: Any) -> bool:
    """True if a (nested) parameter dataclass holds a CasADi symbol in a field: the set was
    made by :func:`hedgedyn.params.symbolic_params` for a parametric plant."""
    if is_symbolic(obj):
        return True
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return any(has_symbols(getattr(obj, f.name)) for f in dataclasses.fields(obj))
    return False


def backend(*xs: Any) -> Any:
    """The module (``casadi`` or ``numpy``) whose functions accept every argument."""
    return ca if any(isinstance(x, _CASADI) for x in xs) else np


def softplus(z: Any, *, lib: Any) -> Any:
    """``log(1 + exp(z))`` without overflow for large ``z``."""
    return lib.fmax(z, 0.0) + lib.log1p(lib.exp(-lib.fabs(z)))
