"""The seed paper's trajectories, Eq. (6) and (7), and the audit of their printed coefficients.

The paper prints each joint's quintic as six rounded coefficients; several contradict the
quintic constraints of Eq. (5). :data:`PAPER_TYPOS` lists them (found by inferring, per joint,
the displacement that the printed coefficients agree on), and :func:`paper_trajectory` builds
the corrected :class:`hedgedyn.kinematics.QuinticTrajectory`. See the errata page.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn.errors import InputError
from hedgedyn.kinematics import QuinticTrajectory

__all__ = [
    "PAPER_DURATION",
    "PAPER_PITCH",
    "PAPER_TARGETS",
    "PAPER_TYPOS",
    "PRINTED_COEFFICIENTS",
    "CoefficientTypo",
    "paper_trajectory",
]


def _readonly(a: ArrayLike) -> NDArray[np.float64]:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


#: Coefficients of Eq. (6) ("top") and Eq. (7) ("side") exactly as printed in section 3.2.
#: Each is an array of shape (6, 4); row k multiplies :math:`t^k`, column j is joint j + 1 (the
#: paper labels all four rows :math:`q_1` and writes t as x). Units rad and s. Several entries
#: contradict the quintic constraints; see :data:`PAPER_TYPOS`.
#:
#: :meta hide-value:
PRINTED_COEFFICIENTS: Final = MappingProxyType(
    {
        "top": _readonly(
            [
                [0.0, 2.1, -2.1, -1.1],
                [0.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0],
                [-0.0028, -0.0081, 0.013, -0.01],
                [0.00042, 0.0012, -0.002, 0.0016],
                [-0.000017, -0.000048, -0.000079, -0.000062],
            ]
        ),
        "side": _readonly(
            [
                [0.0, 2.1, -2.1, -1.1],
                [0.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0],
                [0.0043, -0.0095, -0.0021, 0.022],
                [-0.00064, 0.0012, 0.000032, -0.0033],
                [0.000026, -0.000057, -0.000013, 0.000013],
            ]
        ),
    }
)

#: Duration of the paper's trajectories, s. Implied by the printed coefficients
#: (:math:`t_f = -1.5 a_3 / a_4`, :math:`t_f^2 = 0.6 a_3 / a_5` give 10 s within their
#: rounding for every joint of both equations) and equal to the 10 s simulation time of
#: section 5.
PAPER_DURATION: Final[float] = 10.0

#: Target tool positions of section 3.2 in m, printed in mm as (1050, -300, 1700) for trimming
#: the top and (1050, 480, 500) for trimming the side. They are read in the base frame of
#: Eq. (2), whose :math:`p_z` includes :math:`L_1`; this reading fits the printed trajectories
#: best (docs/theory/trajectory.rst).
#:
#: :meta hide-value:
PAPER_TARGETS: Final = MappingProxyType(
    {"top": _readonly([1.050, -0.300, 1.700]), "side": _readonly([1.050, 0.480, 0.500])}
)

#: Tool pitch of each case in rad, :math:`-\pi/2` ("top") and 0 ("side"). The paper gives no
#: target orientation; hedgedyn assumes, from the task, that trimming the top points the last link
#: down and trimming the side keeps it horizontal. The ends of the printed trajectories have
#: pitch -1.63 and -0.06 rad, which agrees.
#:
#: :meta hide-value:
PAPER_PITCH: Final = MappingProxyType({"top": -math.pi / 2, "side": 0.0})

_QUINTIC_FACTORS = {3: 10.0, 4: -15.0, 5: 6.0}  # a_k = factor * Delta / tf^k, Eq. (5)
_PRINTED_FIGURES = 2  # significant figures of the printed coefficients


@dataclass(frozen=True, slots=True)
class CoefficientTypo:
    """A printed coefficient of Eq. (6) or (7) that contradicts the quintic constraints.

    Attributes
    ----------
    case : str
        ``"top"`` (Eq. 6) or ``"side"`` (Eq. 7).
    joint : int
        Joint number, 1-4.
    power : int
        Power of t the coefficient multiplies, 3-5.
    printed : float
        The value as printed.
    consistent : float
        A value that agrees with the other coefficients of the joint: the printed digits with
        the slip undone, or, for a ``"value"`` typo, the implied value rounded to the printed
        precision (2 significant figures).
    kind : str
        ``"sign"`` (only the sign is wrong), ``"decimal"`` (off by a power of ten),
        ``"sign and decimal"`` or ``"value"`` (a different value).
    """

    case: str
    joint: int
    power: int
    printed: float
    consistent: float
    kind: str


def _round_sig(x: float, figures: int = _PRINTED_FIGURES) -> float:
    """Round ``x`` to ``figures`` significant figures."""
    if x == 0.0:
        return 0.0
    return round(x, figures - 1 - math.floor(math.log10(abs(x))))


def _delta_interval(value: float, power: int, tf: float) -> tuple[float, float]:
    """Interval of Delta = qf - q0 for which a_power rounds to the printed ``value``."""
    half_ulp = 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - _PRINTED_FIGURES + 1)
    scale = tf**power / _QUINTIC_FACTORS[power]
    ends = sorted(((value - half_ulp) * scale, (value + half_ulp) * scale))
    return ends[0], ends[1]


# Slips tried on a coefficient that disagrees with the others of its joint, simplest first:
# (kind, factor applied to the printed value).
_SLIPS = (
    ("sign", -1.0),
    ("decimal", 10.0),
    ("decimal", 0.1),
    ("sign and decimal", -10.0),
    ("sign and decimal", -0.1),
)


def _infer_delta(case: str, joint: int) -> tuple[float, list[CoefficientTypo]]:
    """Infer Delta of one joint from the printed a3, a4, a5 and flag the ones that disagree.

    Each printed coefficient confines Delta to the interval of values for which it rounds to
    its printed digits. The largest set of coefficients whose intervals overlap is taken as
    right; a coefficient outside it is a typo. If flipping its sign or moving its decimal
    point by one place makes it agree, that slip is named and the corrected value also narrows
    Delta; otherwise it is a "value" typo and is ignored. Delta is the midpoint of the
    remaining interval.
    """
    column = PRINTED_COEFFICIENTS[case][:, joint - 1]
    intervals = {k: _delta_interval(float(column[k]), k, PAPER_DURATION) for k in (3, 4, 5)}
    agreeing = []
    for keep in ((3, 4, 5), (3, 4), (3, 5), (4, 5)):
        lo = max(intervals[k][0] for k in keep)
        hi = min(intervals[k][1] for k in keep)
        if lo <= hi:
            agreeing.append((keep, lo, hi))
            if len(keep) == 3:
                break  # all three agree: no typo
    if len(agreeing) != 1:  # pragma: no cover - the printed data has one agreeing set
        raise RuntimeError(f"the printed coefficients of {case} joint {joint} are ambiguous")
    keep, lo, hi = agreeing[0]
    typos = []
    for k in sorted({3, 4, 5} - set(keep)):
        printed = float(column[k])
        for slip, factor in _SLIPS:
            c_lo, c_hi = _delta_interval(printed * factor, k, PAPER_DURATION)
            if max(lo, c_lo) <= min(hi, c_hi):
                lo, hi = max(lo, c_lo), min(hi, c_hi)
                kind, consistent = slip, _round_sig(printed * factor)
                break
        else:
            kind = "value"
            consistent = _round_sig(_QUINTIC_FACTORS[k] * 0.5 * (lo + hi) / PAPER_DURATION**k)
        typos.append(CoefficientTypo(case, joint, k, printed, consistent, kind))
    return 0.5 * (lo + hi), typos


def _audit_paper() -> tuple[dict[str, NDArray[np.float64]], tuple[CoefficientTypo, ...]]:
    deltas: dict[str, NDArray[np.float64]] = {}
    typos: list[CoefficientTypo] = []
    for case in ("top", "side"):
        d = []
        for joint in range(1, 5):
            delta, found = _infer_delta(case, joint)
            d.append(delta)
            typos.extend(found)
        deltas[case] = _readonly(d)
    return deltas, tuple(typos)


_PAPER_DELTAS, _TYPOS = _audit_paper()

#: Every printed coefficient of Eq. (6) and (7) that contradicts the other coefficients of its
#: joint under the quintic constraints of Eq. (5), found by the audit behind
#: :func:`paper_trajectory`.
#:
#: :meta hide-value:
PAPER_TYPOS: Final[tuple[CoefficientTypo, ...]] = _TYPOS


def paper_trajectory(case: Literal["top", "side"]) -> QuinticTrajectory:
    """The joint trajectory of Eq. (6) ("top") or Eq. (7) ("side"), made consistent.

    The initial angles are the printed constant terms :math:`a_0 = (0, 2.1, -2.1, -1.1)` rad
    (known to their printed precision, about ±0.05 rad). The duration is
    :data:`PAPER_DURATION` = 10 s. For each joint the displacement :math:`\\Delta = q_f - q_0`
    is the midpoint of the range for which the printed :math:`a_3, a_4, a_5` round to their
    printed 2 significant figures under :math:`a_3 = 10\\Delta/t_f^3`,
    :math:`a_4 = -15\\Delta/t_f^4`, :math:`a_5 = 6\\Delta/t_f^5`; a printed coefficient that
    no such :math:`\\Delta` reproduces is ignored and listed in :data:`PAPER_TYPOS`.

    Parameters
    ----------
    case : {"top", "side"}
        Trimming the top (Eq. 6) or the side (Eq. 7) of the hedge.

    Returns
    -------
    QuinticTrajectory
        Four joints, ``tf`` = 10 s.

    Raises
    ------
    ValueError
        If ``case`` is neither ``"top"`` nor ``"side"``.
    """
    if case not in ("top", "side"):
        raise InputError(f"case must be 'top' or 'side', got {case!r}")
    q0 = PRINTED_COEFFICIENTS[case][0]
    return QuinticTrajectory(q0, q0 + _PAPER_DELTAS[case], PAPER_DURATION)
