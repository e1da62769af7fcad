"""Membership functions of MATLAB's Fuzzy Logic Toolbox, in closed form.

Every function here takes ``(x, params)`` with ``params`` in exactly the order of the MATLAB
documentation page of the function of the same name (``trimf(x, [a, b, c])``,
``gaussmf(x, [sigma, c])``, ...). The expressions are closed-form (``fmin``/``fmax``, ``exp``,
a two-way select) so that one implementation evaluates

* Python floats (returns a float),
* NumPy arrays of any shape (element-wise, returns an array of the same shape),
* CasADi ``SX``/``MX``/``DM`` expressions (returns an expression: the function can sit inside a
  CasADi graph, e.g. :meth:`hedgedyn.fuzzy.Fis.to_casadi`).

Parameters are validated with the conditions MATLAB enforces (``a <= b <= c`` for ``trimf``,
``sigma != 0`` for ``gaussmf``, ...) whenever they are numbers; a :class:`ValueError` names the
function, the parameter vector and the violated condition. Symbolic (CasADi) parameters are not
validated, so gradients with respect to MF parameters (ANFIS) are possible.

References
----------
MathWorks, Fuzzy Logic Toolbox reference pages ``trimf``, ``trapmf``, ``gaussmf``, ``gauss2mf``,
``gbellmf``, ``sigmf``, ``dsigmf``, ``psigmf``, ``zmf``, ``smf``, ``pimf``; Sugeno output
functions ``constant`` and ``linear`` (``sugfis``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from hedgedyn.errors import InputError

__all__ = [
    "INPUT_MF_TYPES",
    "MF_NUM_PARAMS",
    "OUTPUT_ONLY_MF_TYPES",
    "MembershipFunction",
    "Ops",
    "dsigmf",
    "evaluate_mf",
    "gauss2mf",
    "gaussmf",
    "gbellmf",
    "pimf",
    "psigmf",
    "sigmf",
    "smf",
    "trapmf",
    "trimf",
    "zmf",
]

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


# --------------------------------------------------------------------------------------------
# Backend primitives: the only place where NumPy and CasADi differ.
# --------------------------------------------------------------------------------------------
def _is_symbolic(*values: Any) -> bool:
    return any(isinstance(v, _CASADI_TYPES) for v in values)


class Ops:
    """Element-wise primitives for one backend: ``Ops(False)`` NumPy/float, ``Ops(True)`` CasADi.

    The membership functions here and the norms of :mod:`hedgedyn.fuzzy.system` are written
    once against these primitives, so the same expression serves both backends.

    Parameters
    ----------
    symbolic : bool
        True for CasADi expressions, False for floats and NumPy arrays.
    """

    __slots__ = ("symbolic",)

    def __init__(self, symbolic: bool) -> None:
        self.symbolic = symbolic

    def fmin(self, a: Any, b: Any) -> Any:
        return ca.fmin(a, b) if self.symbolic else np.minimum(a, b)

    def fmax(self, a: Any, b: Any) -> Any:
        return ca.fmax(a, b) if self.symbolic else np.maximum(a, b)

    def clip01(self, a: Any) -> Any:
        return self.fmin(self.fmax(a, 0.0), 1.0)

    def exp(self, a: Any) -> Any:
        return ca.exp(a) if self.symbolic else np.exp(a)

    def sigmoid(self, z: Any) -> Any:
        # SciPy's expit is overflow-free for large |z|; CasADi's exp(inf) = inf gives 0 cleanly.
        if self.symbolic:
            return 1.0 / (1.0 + ca.exp(-z))
        from scipy.special import expit  # here: scipy.special costs 0.2 s of ``import hedgedyn``

        return expit(z)

    def where(self, cond: Any, a: Any, b: Any) -> Any:
        """``a`` where ``cond`` else ``b`` (both branches are evaluated)."""
        return ca.if_else(cond, a, b) if self.symbolic else np.where(cond, a, b)

    def step_ge(self, x: Any, t: float) -> Any:
        """1 where ``x >= t`` else 0."""
        return self.where(x >= t, 1.0, 0.0)

    def step_le(self, x: Any, t: float) -> Any:
        """1 where ``x <= t`` else 0."""
        return self.where(x <= t, 1.0, 0.0)

    def abs(self, a: Any) -> Any:
        return ca.fabs(a) if self.symbolic else np.abs(a)

    def power(self, a: Any, b: Any) -> Any:
        return a**b if self.symbolic else np.power(a, b)


def _prepare(x: Any, params: Any, name: str, n: int) -> tuple[Any, Any, Ops, bool]:
    """Return (x, params, ops, scalar_input) with numeric inputs as float arrays."""
    symbolic = _is_symbolic(x, params) or (
        isinstance(params, Sequence) and any(_is_symbolic(p) for p in params)
    )
    if symbolic:
        if not isinstance(params, Sequence) and isinstance(params, _CASADI_TYPES):
            p = [params[i] for i in range(params.numel())]
        else:
            p = list(params)
        if len(p) != n:
            raise InputError(f"{name} expects {n} parameters, got {len(p)}")
        return x, p, Ops(True), False
    p = np.asarray(params, dtype=np.float64).ravel()
    if p.size != n:
        raise InputError(f"{name} expects {n} parameters, got {p.size}: {p.tolist()}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{name} parameters must be finite, got {p.tolist()}")
    scalar = np.ndim(x) == 0
    return np.asarray(x, dtype=np.float64), [float(v) for v in p], Ops(False), scalar


def _finish(y: Any, scalar: bool) -> Any:
    if scalar:
        return float(y)
    return y


def _numeric(*values: Any) -> bool:
    return not any(_is_symbolic(v) for v in values)


# --------------------------------------------------------------------------------------------
# Building blocks
# --------------------------------------------------------------------------------------------
def _rising(ops: Ops, x: Any, a: Any, b: Any) -> Any:
    """Linear ramp 0 at ``a`` to 1 at ``b``; a step at ``a`` when ``a == b`` (MATLAB)."""
    if _numeric(a, b) and a == b:
        return ops.step_ge(x, a)
    return ops.clip01((x - a) / (b - a))


def _falling(ops: Ops, x: Any, c: Any, d: Any) -> Any:
    """Linear ramp 1 at ``c`` to 0 at ``d``; a step at ``d`` when ``c == d`` (MATLAB)."""
    if _numeric(c, d) and c == d:
        return ops.step_le(x, d)
    return ops.clip01((d - x) / (d - c))


def _s_curve(ops: Ops, x: Any, a: Any, b: Any) -> Any:
    """MATLAB smf: 0 below a, 2t^2 up to the midpoint, 1-2(1-t)^2 up to b, 1 above b."""
    if _numeric(a, b) and a >= b:
        # MATLAB smf.m: "if a >= b, y = x >= (a+b)/2".
        return ops.step_ge(x, 0.5 * (a + b))
    t = ops.clip01((x - a) / (b - a))
    return ops.where(t <= 0.5, 2.0 * t * t, 1.0 - 2.0 * (1.0 - t) * (1.0 - t))


def _z_curve(ops: Ops, x: Any, a: Any, b: Any) -> Any:
    """MATLAB zmf: the mirror image of smf, 1 below a and 0 above b."""
    if _numeric(a, b) and a >= b:
        # MATLAB zmf.m: "if a >= b, y = x <= (a+b)/2".
        return ops.step_le(x, 0.5 * (a + b))
    return 1.0 - _s_curve(ops, x, a, b)


# --------------------------------------------------------------------------------------------
# The MATLAB membership functions
# --------------------------------------------------------------------------------------------
def trimf(x: Any, params: Any) -> Any:
    r"""Triangular MF, ``params = [a, b, c]`` with ``a <= b <= c``.

    .. math:: \mu(x) = \max\left(\min\left(\frac{x-a}{b-a}, \frac{c-x}{c-b}\right), 0\right)

    ``a == b`` (or ``b == c``) gives a vertical left (right) side, as MATLAB's ``trimf``.
    """
    x, (a, b, c), ops, scalar = _prepare(x, params, "trimf", 3)
    if _numeric(a, b, c) and not a <= b <= c:
        raise InputError(f"trimf requires a <= b <= c, got [a, b, c] = {[a, b, c]}")
    return _finish(ops.fmin(_rising(ops, x, a, b), _falling(ops, x, b, c)), scalar)


def trapmf(x: Any, params: Any) -> Any:
    r"""Trapezoidal MF, ``params = [a, b, c, d]`` with ``a <= b`` and ``c <= d``.

    .. math:: \mu(x) = \max\left(\min\left(\frac{x-a}{b-a}, 1, \frac{d-x}{d-c}\right), 0\right)

    As MATLAB's ``trapmf``, ``b > c`` is allowed (the minimum of the two ramps, peak below 1).
    """
    x, (a, b, c, d), ops, scalar = _prepare(x, params, "trapmf", 4)
    if _numeric(a, b, c, d) and not (a <= b and c <= d):
        raise InputError(f"trapmf requires a <= b and c <= d, got [a, b, c, d] = {[a, b, c, d]}")
    return _finish(ops.fmin(_rising(ops, x, a, b), _falling(ops, x, c, d)), scalar)


def _check_sigma(name: str, sigma: Any, params: list[Any]) -> None:
    if _numeric(sigma) and sigma == 0.0:
        raise InputError(f"{name} requires sigma != 0, got params = {params}")


def gaussmf(x: Any, params: Any) -> Any:
    r"""Gaussian MF, ``params = [sigma, c]`` (MATLAB order: width first), ``sigma != 0``.

    .. math:: \mu(x) = \exp\left(-\frac{(x-c)^2}{2\sigma^2}\right)
    """
    x, (sigma, c), ops, scalar = _prepare(x, params, "gaussmf", 2)
    _check_sigma("gaussmf", sigma, [sigma, c])
    return _finish(ops.exp(-((x - c) ** 2) / (2.0 * sigma**2)), scalar)


def gauss2mf(x: Any, params: Any) -> Any:
    r"""Two-sided Gaussian MF, ``params = [sigma1, c1, sigma2, c2]``.

    The left Gaussian (``sigma1``, ``c1``) applies for ``x < c1`` and the right one for
    ``x > c2``; between them the factor is 1. The product of the two factors is returned, so for
    ``c1 > c2`` the peak is below 1, as MATLAB's ``gauss2mf``.
    """
    x, (s1, c1, s2, c2), ops, scalar = _prepare(x, params, "gauss2mf", 4)
    _check_sigma("gauss2mf", s1, [s1, c1, s2, c2])
    _check_sigma("gauss2mf", s2, [s1, c1, s2, c2])
    left = ops.exp(-(ops.fmin(x - c1, 0.0) ** 2) / (2.0 * s1**2))
    right = ops.exp(-(ops.fmax(x - c2, 0.0) ** 2) / (2.0 * s2**2))
    return _finish(left * right, scalar)


def gbellmf(x: Any, params: Any) -> Any:
    r"""Generalised bell MF, ``params = [a, b, c]``, ``a != 0``.

    .. math:: \mu(x) = \frac{1}{1 + \left|\frac{x-c}{a}\right|^{2b}}
    """
    x, (a, b, c), ops, scalar = _prepare(x, params, "gbellmf", 3)
    if _numeric(a) and a == 0.0:
        raise InputError(f"gbellmf requires a != 0, got [a, b, c] = {[a, b, c]}")
    if ops.symbolic:
        y = 1.0 / (1.0 + ops.power(((x - c) / a) ** 2, b))
    else:
        with np.errstate(over="ignore", divide="ignore"):  # 1 / (1 + inf) = 0 exactly
            y = 1.0 / (1.0 + np.power(((x - c) / a) ** 2, b))
    return _finish(y, scalar)


def sigmf(x: Any, params: Any) -> Any:
    r"""Sigmoidal MF, ``params = [a, c]``.

    .. math:: \mu(x) = \frac{1}{1 + e^{-a(x-c)}}
    """
    x, (a, c), ops, scalar = _prepare(x, params, "sigmf", 2)
    return _finish(ops.sigmoid(a * (x - c)), scalar)


def dsigmf(x: Any, params: Any) -> Any:
    r"""Difference of two sigmoids, ``params = [a1, c1, a2, c2]``.

    .. math:: \mu(x) = \left|\frac{1}{1+e^{-a_1(x-c_1)}} - \frac{1}{1+e^{-a_2(x-c_2)}}\right|
    """
    x, (a1, c1, a2, c2), ops, scalar = _prepare(x, params, "dsigmf", 4)
    return _finish(ops.abs(ops.sigmoid(a1 * (x - c1)) - ops.sigmoid(a2 * (x - c2))), scalar)


def psigmf(x: Any, params: Any) -> Any:
    r"""Product of two sigmoids, ``params = [a1, c1, a2, c2]``.

    .. math:: \mu(x) = \frac{1}{1+e^{-a_1(x-c_1)}} \cdot \frac{1}{1+e^{-a_2(x-c_2)}}
    """
    x, (a1, c1, a2, c2), ops, scalar = _prepare(x, params, "psigmf", 4)
    return _finish(ops.sigmoid(a1 * (x - c1)) * ops.sigmoid(a2 * (x - c2)), scalar)


def smf(x: Any, params: Any) -> Any:
    r"""S-shaped MF, ``params = [a, b]`` (foot, shoulder).

    With :math:`t = (x-a)/(b-a)` clipped to [0, 1]: :math:`2t^2` for :math:`t \le 1/2`, else
    :math:`1 - 2(1-t)^2`. For ``a >= b`` MATLAB's step ``x >= (a+b)/2`` is returned.
    """
    x, (a, b), ops, scalar = _prepare(x, params, "smf", 2)
    return _finish(_s_curve(ops, x, a, b), scalar)


def zmf(x: Any, params: Any) -> Any:
    r"""Z-shaped MF, ``params = [a, b]`` (shoulder, foot): ``1 - smf(x, [a, b])``.

    For ``a >= b`` MATLAB's step ``x <= (a+b)/2`` is returned.
    """
    x, (a, b), ops, scalar = _prepare(x, params, "zmf", 2)
    return _finish(_z_curve(ops, x, a, b), scalar)


def pimf(x: Any, params: Any) -> Any:
    r"""Pi-shaped MF, ``params = [a, b, c, d]``: ``smf(x, [a, b]) * zmf(x, [c, d])``."""
    x, (a, b, c, d), ops, scalar = _prepare(x, params, "pimf", 4)
    return _finish(_s_curve(ops, x, a, b) * _z_curve(ops, x, c, d), scalar)


_INPUT_MFS: dict[str, tuple[Callable[[Any, Any], Any], int]] = {
    "trimf": (trimf, 3),
    "trapmf": (trapmf, 4),
    "gaussmf": (gaussmf, 2),
    "gauss2mf": (gauss2mf, 4),
    "gbellmf": (gbellmf, 3),
    "sigmf": (sigmf, 2),
    "dsigmf": (dsigmf, 4),
    "psigmf": (psigmf, 4),
    "zmf": (zmf, 2),
    "smf": (smf, 2),
    "pimf": (pimf, 4),
}

#: MF types usable on inputs and on Mamdani outputs.
INPUT_MF_TYPES: tuple[str, ...] = tuple(_INPUT_MFS)
#: Sugeno output "MFs": a constant ``[c]`` or a linear function ``[c1 ... cn c0]`` of the inputs.
OUTPUT_ONLY_MF_TYPES: tuple[str, ...] = ("constant", "linear")
#: Number of parameters of each MF type (``linear``: number of inputs + 1, so ``None``).
MF_NUM_PARAMS: dict[str, int | None] = {
    **{k: n for k, (_, n) in _INPUT_MFS.items()},
    "constant": 1,
    "linear": None,
}


def evaluate_mf(mf_type: str, x: Any, params: Any) -> Any:
    """Evaluate the MF named ``mf_type`` (a MATLAB name, e.g. ``"gaussmf"``) at ``x``.

    Raises
    ------
    ValueError
        If ``mf_type`` is not one of :data:`INPUT_MF_TYPES`.
    """
    try:
        func = _INPUT_MFS[mf_type][0]
    except KeyError:
        raise InputError(
            f"unknown membership function type {mf_type!r}; expected one of {INPUT_MF_TYPES}"
        ) from None
    return func(x, params)


@dataclass(frozen=True, slots=True)
class MembershipFunction:
    """A named membership function of a fuzzy variable.

    Parameters
    ----------
    name : str
        The linguistic label, e.g. ``"NL"``.
    type : str
        A MATLAB MF name (:data:`INPUT_MF_TYPES`), or ``"constant"``/``"linear"`` for Sugeno
        outputs.
    params : tuple of float
        Parameters in MATLAB's order for that type.

    Raises
    ------
    ValueError
        For an unknown type, a wrong number of parameters or parameters violating the type's
        conditions (checked by evaluating the MF once).
    """

    name: str
    type: str
    params: tuple[float, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.type not in MF_NUM_PARAMS:
            raise InputError(
                f"membership function {self.name!r}: unknown type {self.type!r}; expected one "
                f"of {INPUT_MF_TYPES + OUTPUT_ONLY_MF_TYPES}"
            )
        params = tuple(float(p) for p in np.asarray(self.params, dtype=np.float64).ravel())
        object.__setattr__(self, "params", params)
        if not all(math.isfinite(p) for p in params):
            raise InputError(f"membership function {self.name!r}: non-finite params {params}")
        n = MF_NUM_PARAMS[self.type]
        if n is not None and len(params) != n:
            raise InputError(
                f"membership function {self.name!r} of type {self.type!r} expects {n} "
                f"parameters, got {len(params)}: {list(params)}"
            )
        if self.type == "linear" and len(params) < 1:
            raise InputError(f"linear output function {self.name!r} needs at least [c0]")
        if self.type in _INPUT_MFS:
            evaluate_mf(self.type, 0.0, params)  # raises on an illegal parameter condition

    @property
    def is_output_function(self) -> bool:
        """True for the Sugeno output types ``constant`` and ``linear``."""
        return self.type in OUTPUT_ONLY_MF_TYPES

    def __call__(self, x: Any) -> Any:
        """Membership degree at ``x`` (float, array or CasADi expression).

        For ``constant`` the constant is returned (broadcast to ``x``'s shape); ``linear`` needs
        all inputs, see :meth:`sugeno_value`.
        """
        if self.type == "constant":
            return self.params[0] + 0.0 * x
        if self.type == "linear":
            raise InputError(
                f"linear output function {self.name!r} depends on all inputs: use sugeno_value"
            )
        return evaluate_mf(self.type, x, self.params)

    def sugeno_value(self, inputs: Sequence[Any]) -> Any:
        """Value of a Sugeno output function for the input values ``inputs`` (one per input).

        ``constant``: ``c``; ``linear``: ``c1*x1 + ... + cn*xn + c0`` (MATLAB order, constant
        last). Each ``inputs[i]`` may be a float, an array (vectorised) or a CasADi expression.
        """
        if self.type == "constant":
            return self.params[0] + 0.0 * inputs[0] if len(inputs) else self.params[0]
        if self.type != "linear":
            raise InputError(f"{self.name!r} of type {self.type!r} is not a Sugeno output")
        if len(self.params) != len(inputs) + 1:
            raise InputError(
                f"linear output function {self.name!r} has {len(self.params)} coefficients; "
                f"a system with {len(inputs)} inputs needs {len(inputs) + 1}"
            )
        value: Any = self.params[-1]
        for coef, xi in zip(self.params[:-1], inputs, strict=True):
            value = value + coef * xi
        return value
