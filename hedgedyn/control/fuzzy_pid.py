"""The fuzzy-PID gain scheduler of the seed paper (section 4.4.1, Figure 7).

Two inputs, the tracking error ``e`` (rad) and its rate ``ec`` (rad/s), are mapped by the
quantisation factors ``ke``, ``kec`` onto the fuzzy universes ``E`` in [-6, 6] and ``EC`` in
[-3, 3] (saturated at the edges). A 2-input, 3-output Mamdani system with seven Gaussian MFs
{NL, NM, NS, ZE, PS, PM, PL} on every variable and 49 rules per output gives the gain
increments ΔKp in [-3, 3], ΔKi in [-0.03, 0.03] and ΔKd in [-0.6, 0.6]; the controller uses
``Kp = Kp0 + ΔKp`` and likewise for Ki and Kd (the PID law itself lives in
:mod:`hedgedyn.control`).

The paper prints neither its rule tables nor the MF widths. The defaults here are:

* **Rule tables**: the classic self-tuning tables of Liu Jinkun, *Advanced PID Control and
  MATLAB Simulation* (Publishing House of Electronics Industry), with the labels NB/ZO renamed
  NL/ZE as in the paper. ΔKd has a known one-cell variant, (E = PM, EC = NM): the book prints
  NS, many reproductions print PS. The default :data:`KD_TABLE` keeps the book's NS, because
  the paper's authors work in MATLAB from that literature and nothing in the paper suggests an
  edit; :data:`KD_TABLE_PS` holds the variant (``fuzzy_pid_fis(kd_table=KD_TABLE_PS)``).
* **MFs**: seven Gaussians per variable with centres evenly spaced over the universe and the
  width at which neighbours cross at membership 1/2,
  ``sigma = h / (2 sqrt(2 ln 2))`` with ``h`` the centre spacing (the grid partition of
  MATLAB's ``genfis1`` for ``gaussmf``). Assumed: the paper states only "Gaussian".
* **Inference**: MATLAB's Mamdani defaults (AND min, implication min, aggregation max,
  centroid on 101 points), which the paper's MATLAB/Simulink model would use unless changed.
* **Quantisation factors**: ``ke = 6 / e_max`` and ``kec = 3 / ec_max`` where ``e_max`` and
  ``ec_max`` are the largest tracking error and error rate expected (e.g. the peaks of the
  fixed-gain PID run on the same scenario), so that the expected signal spans the universe;
  larger values saturate at the universe edge. See :meth:`FuzzyGainScheduler.from_error_bounds`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn._jit import c_compiler, compile_function
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.fuzzy.membership import MembershipFunction
from hedgedyn.fuzzy.system import Fis, Rule, Variable

__all__ = [
    "DKD_RANGE",
    "DKI_RANGE",
    "DKP_RANGE",
    "EC_RANGE",
    "E_RANGE",
    "KD_TABLE",
    "KD_TABLE_PS",
    "KI_TABLE",
    "KP_TABLE",
    "LABELS",
    "FuzzyGainScheduler",
    "default_fis_path",
    "fuzzy_pid_fis",
    "gaussian_partition",
    "require_finite_errors",
]

#: Linguistic labels of every variable, in MF order (section 4.4.1).
LABELS: tuple[str, ...] = ("NL", "NM", "NS", "ZE", "PS", "PM", "PL")

#: Universe of the quantised error E (section 4.4.1).
E_RANGE: tuple[float, float] = (-6.0, 6.0)
#: Universe of the quantised error rate EC (section 4.4.1).
EC_RANGE: tuple[float, float] = (-3.0, 3.0)
#: Universe of ΔKp (section 4.4.1).
DKP_RANGE: tuple[float, float] = (-3.0, 3.0)
#: Universe of ΔKi (section 4.4.1).
DKI_RANGE: tuple[float, float] = (-0.03, 0.03)
#: Universe of ΔKd (section 4.4.1).
DKD_RANGE: tuple[float, float] = (-0.6, 0.6)

Table = tuple[tuple[str, ...], ...]


def _table(text: str) -> Table:
    return tuple(tuple(row.split()) for row in text.strip().splitlines())


#: ΔKp rules (Liu Jinkun): row = E (NL..PL, top to bottom), column = EC (NL..PL).
KP_TABLE: Table = _table(
    """
    PL PL PM PM PS ZE ZE
    PL PL PM PS PS ZE NS
    PM PM PM PS ZE NS NS
    PM PM PS ZE NS NM NM
    PS PS ZE NS NS NM NM
    PS ZE NS NM NM NM NL
    ZE ZE NM NM NM NL NL
    """
)
#: ΔKi rules (Liu Jinkun): row = E, column = EC.
KI_TABLE: Table = _table(
    """
    NL NL NM NM NS ZE ZE
    NL NL NM NS NS ZE ZE
    NL NM NS NS ZE PS PS
    NM NM NS ZE PS PM PM
    NM NS ZE PS PS PM PL
    ZE ZE PS PS PM PL PL
    ZE ZE PS PM PM PL PL
    """
)
#: ΔKd rules as printed by Liu Jinkun (cell E = PM, EC = NM is NS): row = E, column = EC.
KD_TABLE: Table = _table(
    """
    PS NS NL NL NL NM PS
    PS NS NL NM NM NS ZE
    ZE NS NM NM NS NS ZE
    ZE NS NS NS NS NS ZE
    ZE ZE ZE ZE ZE ZE ZE
    PL NS PS PS PS PS PL
    PL PM PM PM PS PS PL
    """
)
#: The common variant of :data:`KD_TABLE` with PS in cell (E = PM, EC = NM).
KD_TABLE_PS: Table = tuple(
    tuple("PS" if (i, j) == (5, 1) else c for j, c in enumerate(row))
    for i, row in enumerate(KD_TABLE)
)


def gaussian_partition(
    universe: tuple[float, float], labels: Sequence[str] = LABELS
) -> tuple[MembershipFunction, ...]:
    """Evenly spaced Gaussian MFs over ``universe``, neighbours crossing at 1/2.

    Centres ``linspace(lo, hi, n)``; ``sigma = h / (2 sqrt(2 ln 2))`` with
    ``h = (hi - lo) / (n - 1)`` (MATLAB ``genfis1`` grid partition). Returns MATLAB
    ``gaussmf`` MFs with ``params = (sigma, centre)``.
    """
    lo, hi = float(universe[0]), float(universe[1])
    n = len(labels)
    if n < 2 or not lo < hi:
        raise InputError(f"need >= 2 labels and lo < hi, got {n} labels and {universe}")
    h = (hi - lo) / (n - 1)
    sigma = h / (2.0 * math.sqrt(2.0 * math.log(2.0)))
    centres = np.linspace(lo, hi, n)
    return tuple(
        MembershipFunction(lab, "gaussmf", (sigma, float(c)))
        for lab, c in zip(labels, centres, strict=True)
    )


def _table_indices(table: Any, name: str) -> NDArray[np.int64]:
    """A 7x7 table of labels (or 1-based MF indices) -> int array of 1-based indices."""
    rows = [list(r) for r in table]
    if len(rows) != len(LABELS) or any(len(r) != len(LABELS) for r in rows):
        raise InputError(
            f"{name} must be {len(LABELS)}x{len(LABELS)} (rows E, columns EC), got "
            f"{[len(r) for r in rows]}"
        )
    out = np.empty((len(LABELS), len(LABELS)), dtype=np.int64)
    for i, row in enumerate(rows):
        for j, cell in enumerate(row):
            if isinstance(cell, str):
                label = {"NB": "NL", "PB": "PL", "ZO": "ZE", "Z0": "ZE", "Z": "ZE"}.get(
                    cell.upper(), cell.upper()
                )
                if label not in LABELS:
                    raise InputError(
                        f"{name}[{i}][{j}] = {cell!r} is not one of {LABELS} (or NB/ZO/PB)"
                    )
                out[i, j] = LABELS.index(label) + 1
            else:
                k = int(cell)
                if k != cell or not 1 <= k <= len(LABELS):
                    raise InputError(f"{name}[{i}][{j}] = {cell!r}: expected a label or 1..7")
                out[i, j] = k
    return out


def fuzzy_pid_fis(
    *,
    kp_table: Any = KP_TABLE,
    ki_table: Any = KI_TABLE,
    kd_table: Any = KD_TABLE,
    e_range: tuple[float, float] = E_RANGE,
    ec_range: tuple[float, float] = EC_RANGE,
    dkp_range: tuple[float, float] = DKP_RANGE,
    dki_range: tuple[float, float] = DKI_RANGE,
    dkd_range: tuple[float, float] = DKD_RANGE,
    num_points: int = 101,
    name: str = "fuzzy_pid",
) -> Fis:
    """The paper's fuzzy-PID system (section 4.4.1) as a :class:`~hedgedyn.fuzzy.Fis`.

    Parameters
    ----------
    kp_table, ki_table, kd_table : 7x7 nested sequences
        Rule tables: ``table[i][j]`` is the label (``"NL"`` ... ``"PL"``; ``NB``/``ZO``/``PB``
        accepted) or 1-based MF index of the output for E = ``LABELS[i]`` and
        EC = ``LABELS[j]``. Defaults: Liu Jinkun's tables (:data:`KP_TABLE`,
        :data:`KI_TABLE`, :data:`KD_TABLE`).
    e_range, ec_range, dkp_range, dki_range, dkd_range : (float, float)
        Universes (defaults: section 4.4.1).
    num_points : int
        Centroid samples per output (MATLAB default 101).
    name : str
        System name.

    Returns
    -------
    Fis
        Mamdani, inputs ``("E", "EC")``, outputs ``("dKp", "dKi", "dKd")``, 49 rules in the
        order E-major (rule ``7*i + j + 1`` is row i, column j of the tables).
    """
    tables = [
        _table_indices(kp_table, "kp_table"),
        _table_indices(ki_table, "ki_table"),
        _table_indices(kd_table, "kd_table"),
    ]
    inputs = (
        Variable("E", e_range, gaussian_partition(e_range)),
        Variable("EC", ec_range, gaussian_partition(ec_range)),
    )
    outputs = (
        Variable("dKp", dkp_range, gaussian_partition(dkp_range)),
        Variable("dKi", dki_range, gaussian_partition(dki_range)),
        Variable("dKd", dkd_range, gaussian_partition(dkd_range)),
    )
    n = len(LABELS)
    rules = tuple(
        Rule((i + 1, j + 1), tuple(float(t[i, j]) for t in tables))
        for i in range(n)
        for j in range(n)
    )
    return Fis(name, "mamdani", inputs, outputs, rules, num_points=num_points)


def default_fis_path() -> Path:
    """Path of the shipped ``fuzzy_pid.fis`` (the default system, for MATLAB's ``readfis``)."""
    return Path(str(resources.files("hedgedyn.control") / "data" / "fuzzy_pid.fis"))


def require_finite_errors(e: NDArray[np.float64], ec: NDArray[np.float64]) -> None:
    """Raise :class:`~hedgedyn.errors.InputError` naming the first non-finite ``e`` or ``ec``.

    Shared by the fuzzy and ANFIS gain schedules; both arrays are 1-D, one entry per joint.
    """
    if np.isfinite(e).all() and np.isfinite(ec).all():
        return
    for label, arr in (("e", e), ("ec", ec)):
        bad = ~np.isfinite(arr)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise InputError(f"{label}[{j}] = {arr[j]}: the tracking error must be finite")


def _as_factor(value: Any, name: str) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(f"{name} must be a positive number or 1-D array of them, got {value!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True, slots=True)
class FuzzyGainScheduler:
    """Maps tracking errors to PID gain increments through the fuzzy-PID system.

    ``(ΔKp, ΔKi, ΔKd) = FIS(sat(ke * e), sat(kec * ec))`` per joint, with ``sat`` the
    saturation to the FIS input ranges.

    Parameters
    ----------
    ke : float or sequence of float
        Quantisation factor of the error, 1/rad (E = ke * e). One value for all joints or one
        per joint.
    kec : float or sequence of float
        Quantisation factor of the error rate, s/rad (EC = kec * ec).
    fis : Fis
        A 2-input, 3-output system (default :func:`fuzzy_pid_fis`); e.g. a user's
        ``read_fis("my_rules.fis")``.
    backend : {"numpy", "casadi", "casadi-jit"}
        Evaluator used by ``__call__``: the vectorised NumPy path (default, fastest per call
        for a few joints in measurements on the project machine, see
        ``benchmarks/fuzzy_bench.py``), CasADi's virtual machine, or CasADi JIT-compiled C
        (needs a C compiler; about 2 s to build once). All give the same values to rounding.

    Notes
    -----
    The CasADi functions are built on first use for each number of joints and cached
    (:meth:`casadi_function`), and can be embedded in a larger CasADi graph.
    """

    ke: float | tuple[float, ...]
    kec: float | tuple[float, ...]
    fis: Fis = field(default_factory=fuzzy_pid_fis)
    backend: str = "numpy"
    _functions: dict[tuple[int, bool], ca.Function] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    _lower: NDArray[np.float64] = field(default=None, init=False, repr=False, compare=False)  # type: ignore[assignment]
    _upper: NDArray[np.float64] = field(default=None, init=False, repr=False, compare=False)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        ke, kec = _as_factor(self.ke, "ke"), _as_factor(self.kec, "kec")
        object.__setattr__(self, "ke", ke[0] if len(ke) == 1 else ke)
        object.__setattr__(self, "kec", kec[0] if len(kec) == 1 else kec)
        if not isinstance(self.fis, Fis):
            raise InputTypeError(
                f"fis must be a hedgedyn.fuzzy.Fis, got {type(self.fis).__name__}"
            )
        if self.backend not in ("numpy", "casadi", "casadi-jit"):
            raise InputError(
                f"backend must be 'numpy', 'casadi' or 'casadi-jit', got {self.backend!r}"
            )
        if self.fis.n_inputs != 2 or self.fis.n_outputs != 3:
            raise InputError(
                f"the gain scheduler needs a FIS with 2 inputs (E, EC) and 3 outputs "
                f"(dKp, dKi, dKd); {self.fis.name!r} has {self.fis.n_inputs} and "
                f"{self.fis.n_outputs}"
            )
        (elo, ehi), (clo, chi) = self.fis.inputs[0].range, self.fis.inputs[1].range
        object.__setattr__(self, "_lower", np.array([elo, clo]))
        object.__setattr__(self, "_upper", np.array([ehi, chi]))

    @classmethod
    def from_error_bounds(
        cls, e_max: ArrayLike, ec_max: ArrayLike, fis: Fis | None = None
    ) -> FuzzyGainScheduler:
        """Quantisation by the documented rule ``ke = E_max / e_max``, ``kec = EC_max / ec_max``.

        Parameters
        ----------
        e_max : float or array_like
            Largest expected absolute tracking error (rad), per joint or common.
        ec_max : float or array_like
            Largest expected absolute error rate (rad/s).
        fis : Fis, optional
            The system (default :func:`fuzzy_pid_fis`); its input ranges' upper ends are
            ``E_max`` and ``EC_max`` (6 and 3 in the paper).
        """
        fis = fuzzy_pid_fis() if fis is None else fis
        e_max_a = np.asarray(_as_factor(e_max, "e_max"))
        ec_max_a = np.asarray(_as_factor(ec_max, "ec_max"))
        ke = fis.inputs[0].range[1] / e_max_a
        kec = fis.inputs[1].range[1] / ec_max_a
        return cls(tuple(ke), tuple(kec), fis)

    def _factors(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        ke = np.broadcast_to(np.asarray(self.ke, dtype=np.float64), (n,))
        kec = np.broadcast_to(np.asarray(self.kec, dtype=np.float64), (n,))
        return ke, kec

    def _check(self, e: ArrayLike, ec: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        e_a = np.atleast_1d(np.asarray(e, dtype=np.float64))
        ec_a = np.atleast_1d(np.asarray(ec, dtype=np.float64))
        if e_a.ndim != 1 or e_a.shape != ec_a.shape:
            raise InputError(
                f"e and ec must be 1-D arrays of the same length (one per joint), got shapes "
                f"{np.shape(e)} and {np.shape(ec)}"
            )
        require_finite_errors(e_a, ec_a)
        for label, k in (("ke", self.ke), ("kec", self.kec)):
            if isinstance(k, tuple) and len(k) != e_a.size:
                raise InputError(f"{label} has {len(k)} entries but {e_a.size} joints were given")
        return e_a, ec_a

    def quantise(self, e: ArrayLike, ec: ArrayLike) -> NDArray[np.float64]:
        """Quantised, saturated fuzzy inputs, shape (n_joints, 2): columns E, EC."""
        e_a, ec_a = self._check(e, ec)
        out = np.empty((e_a.size, 2))
        np.multiply(self.ke, e_a, out=out[:, 0])
        np.multiply(self.kec, ec_a, out=out[:, 1])
        np.minimum(out, self._upper, out=out)
        np.maximum(out, self._lower, out=out)
        return out

    def evaluate_numpy(self, e: ArrayLike, ec: ArrayLike) -> NDArray[np.float64]:
        """Gain increments by the NumPy path, shape (n_joints, 3): ΔKp, ΔKi, ΔKd."""
        return np.atleast_2d(self.fis.evaluate(self.quantise(e, ec)))

    def casadi_function(
        self,
        n_joints: int,
        *,
        vectorised: bool | None = None,
        lookup: bool | int = False,
        lookup_method: Literal["linear", "bspline"] = "linear",
    ) -> ca.Function:
        """Compiled ``f(e[n], ec[n]) -> dk[n, 3]`` including quantisation and saturation.

        An ``SX`` Function whose inference is one call node per joint to a single
        :meth:`Fis.to_casadi` function (``never_inline``): embedded in a larger graph (the
        compiled loop of :mod:`~hedgedyn.simulation.rk4`) the 49-rule system appears once, not
        once per joint, and code generated from it calls it per joint. With
        ``backend="casadi-jit"`` the function is compiled to C
        (:func:`hedgedyn.simulation.rk4.compile_function`, cached on disk).

        Parameters
        ----------
        n_joints : int
        vectorised : bool or None
            Form of the per-joint inference (:meth:`Fis.to_casadi`): ``True`` the ``MX`` vector
            form (fastest in CasADi's virtual machine, about 3x the scalar form), ``False`` the
            scalar ``SX`` form (fastest once generated to C, about 1.7x the vector form:
            ``docs/theory/performance.rst``). ``None``: scalar when a C compiler is present
            (the compiled loop then JIT-compiled it), else vector. Same values to rounding.
        lookup : bool or int
            Infer by the FIS's lookup table instead (:meth:`hedgedyn.fuzzy.Fis.to_lookup` on a
            grid over E x EC; an int gives its points per input, True the default 97), which
            makes the ``"continuous"`` engine's FPID an order of magnitude faster than exact
            inference (``docs/theory/performance.rst``).
        lookup_method : {"linear", "bspline"}
            Interpolation of the table. ``"linear"`` (default; the 2-D lookup-table block of
            Simulink interpolates so): within 0.30 / 0.30 / 0.68 % of each increment's range
            on the paper's system (97 x 97), against 0.21 / 0.21 / 0.58 % for the cubic
            B-spline, whose 99th percentiles are no better (0.09-0.12 % both): the surface of
            triangular sets, min/max and the centroid is piecewise smooth with kinks, where a
            cubic gains little. Both stay below the 0.40-0.83 % by which MATLAB's 101-point
            output sampling moves the surface. Compiled, linear costs 84 ns per evaluation
            and 181 ns per Jacobian against 158 and 561 ns, and IDAS takes the same number of
            steps with either (9,831 and 9,965 on the top case), so the continuous FPID is
            about 15 % faster.
        """
        if vectorised is None:
            vectorised = self.fis.vectorisable and c_compiler() is None
        if not isinstance(lookup, bool) and (
            not isinstance(lookup, (int, np.integer)) or lookup < 4
        ):
            raise InputError(f"lookup must be a bool or >= 4 points per input, got {lookup!r}")
        if lookup_method not in ("linear", "bspline"):
            raise InputError(f"lookup_method must be 'linear' or 'bspline', got {lookup_method!r}")
        key = (n_joints, bool(vectorised), lookup, lookup_method)
        if key not in self._functions:
            e = ca.SX.sym("e", n_joints)
            ec = ca.SX.sym("ec", n_joints)
            ke, kec = self._factors(n_joints)
            (elo, ehi), (clo, chi) = self.fis.inputs[0].range, self.fis.inputs[1].range
            E = ca.fmin(ca.fmax(ca.DM(ke) * e, elo), ehi)
            EC = ca.fmin(ca.fmax(ca.DM(kec) * ec, clo), chi)
            if lookup is False:
                single = self.fis.to_casadi(never_inline=True, vectorised=bool(vectorised))
            else:
                single = self.fis.to_lookup(
                    None if lookup is True else int(lookup), method=lookup_method
                )
            rows = [single(ca.vertcat(E[j], EC[j])).T for j in range(n_joints)]
            f = ca.Function("fuzzy_gains", [e, ec], [ca.vertcat(*rows)], ["e", "ec"], ["dk"])
            if self.backend == "casadi-jit":
                f = compile_function(f)
            self._functions[key] = f
        return self._functions[key]

    def __call__(self, e: ArrayLike, ec: ArrayLike) -> NDArray[np.float64]:
        """Gain increments (ΔKp, ΔKi, ΔKd) per joint, shape (n_joints, 3).

        Parameters
        ----------
        e : array_like
            Tracking errors (rad), shape (n_joints,).
        ec : array_like
            Error rates (rad/s), shape (n_joints,).

        Raises
        ------
        ValueError
            On NaN/inf (naming the joint) or mismatched shapes.
        """
        if self.backend == "numpy":
            return self.evaluate_numpy(e, ec)
        e_a, ec_a = self._check(e, ec)
        # The virtual machine runs the vector form fastest; JIT-compiled C the scalar one.
        vec = self.backend == "casadi" and self.fis.vectorisable
        f = self.casadi_function(e_a.size, vectorised=vec)
        return np.asarray(f(e_a, ec_a), dtype=np.float64).reshape(e_a.size, 3)
