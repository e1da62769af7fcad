"""The layers of an ANFIS as functions of its parameters: forward pass, design matrix, derivatives.

:class:`Structure` is the fixed part of a network (membership-function types and counts, the
rule list) with the index arrays that vectorise the five layers of the seed paper's
Eq. (18)-(23). Its methods take the parameters as arguments, so the network
(:class:`hedgedyn.anfis.Anfis`) and every training method (:mod:`hedgedyn.anfis.training`,
:mod:`hedgedyn.anfis.varpro`) evaluate the same layers without reaching into each other.

Premise parameters are one flat vector ``theta``: input by input, MF by MF, each MF's
parameters in MATLAB's order (``gaussmf`` ``[sigma, c]``, ``gbellmf`` ``[a, b, c]``).
Consequents are a table of shape ``(n_rules, n_inputs + 1)`` (first order, ``[p_1..p_n, r]``)
or ``(n_rules, 1)`` (zero order). The derivations are on the ANFIS theory page.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn.errors import InputError

__all__ = ["MF_TYPES", "Structure", "check_mf_params"]

#: Membership-function types an ANFIS supports, with their parameter counts.
MF_TYPES: dict[str, int] = {"gaussmf": 2, "gbellmf": 3}

#: log(1e-150): normalised strengths below e^-345 of the strongest rule are set to 0 (they
#: change the output by < 1e-150 relative; left in, they underflow to subnormal numbers in
#: the QR and gradient products: a dgeqrf of a 4000 x 147 matrix with half its entries
#: subnormal ran 7x slower than a normal one on the development machine).
_LOG_TINY = -345.0


def check_mf_params(kind: str, params: NDArray[np.float64], where: str) -> None:
    """Raise :class:`~hedgedyn.errors.InputError` if MF parameters are invalid.

    Parameters
    ----------
    kind : {"gaussmf", "gbellmf"}
    params : ndarray, shape (n_mfs, MF_TYPES[kind])
        One MF per row, MATLAB's order.
    where : str
        Prefix of the error message (``"input 0"``).
    """
    if not np.all(np.isfinite(params)):
        raise InputError(f"{where}: {kind} parameters must be finite, got {params.tolist()}")
    if kind == "gaussmf" and np.any(params[:, 0] == 0.0):
        raise InputError(f"{where}: gaussmf sigma must be nonzero, got {params[:, 0].tolist()}")
    if kind == "gbellmf":
        if np.any(params[:, 0] == 0.0):
            raise InputError(f"{where}: gbellmf a must be nonzero, got {params[:, 0].tolist()}")
        if np.any(params[:, 1] <= 0.0):
            raise InputError(f"{where}: gbellmf b must be positive, got {params[:, 1].tolist()}")


class Structure:
    """The fixed part of an ANFIS and the index arrays of its vectorised layers.

    Parameters
    ----------
    mf_types : sequence of str, length n_inputs
        MF type of each input, a key of :data:`MF_TYPES`.
    n_mfs : sequence of int, length n_inputs
        MFs per input.
    rules : array_like of int, shape (n_rules, n_inputs)
        0-based MF index of each input in each rule (already validated by the caller).
    order : {0, 1}
        Sugeno order: 1 for linear consequents, 0 for constant ones.

    Notes
    -----
    Immutable: the arrays it exposes are read-only views. Built once per network; the
    incidence matrix :attr:`incidence` is dense, ``n_rules x sum(n_mfs)`` float64.
    """

    __slots__ = (
        "_groups",
        "_inc",
        "_inc_T",
        "_mf_offset",
        "_mf_types",
        "_n_mfs",
        "_order",
        "_par_offset",
        "_param_input",
        "_param_mf",
        "_param_role",
        "_rules",
    )

    def __init__(
        self, mf_types: Sequence[str], n_mfs: Sequence[int], rules: ArrayLike, order: int
    ) -> None:
        self._mf_types = tuple(mf_types)
        self._n_mfs = tuple(int(m) for m in n_mfs)
        n_in = len(self._mf_types)
        if len(self._n_mfs) != n_in:
            raise InputError(f"n_mfs has {len(self._n_mfs)} entries, expected {n_in}")
        if order not in (0, 1):
            raise InputError(f"order must be 0 or 1, got {order!r}")
        self._order = int(order)
        self._rules = np.array(rules, dtype=np.int64)
        self._rules.setflags(write=False)
        mf_offset = np.concatenate([[0], np.cumsum(self._n_mfs)]).astype(np.int64)
        npar = [MF_TYPES[k] for k in self._mf_types]
        par_offset = np.concatenate(
            [[0], np.cumsum([m * p for m, p in zip(self._n_mfs, npar, strict=True)])]
        ).astype(np.int64)
        groups: dict[str, dict[str, list[int]]] = {
            k: {"mf": [], "col": [], "par": []} for k in MF_TYPES
        }
        param_mf, param_input, param_role = [], [], []
        for i, kind in enumerate(self._mf_types):
            for j in range(self._n_mfs[i]):
                g = groups[kind]
                g["mf"].append(int(mf_offset[i] + j))
                g["col"].append(i)
                g["par"].append(int(par_offset[i] + j * npar[i]))
                param_mf += [int(mf_offset[i] + j)] * npar[i]
                param_input += [i] * npar[i]
                # 0: width (sigma or a), 1: exponent (b), 2: centre (c)
                param_role += [0, 2] if kind == "gaussmf" else [0, 1, 2]
        self._groups = {
            k: tuple(np.array(g[f], dtype=np.int64) for f in ("mf", "col", "par"))
            for k, g in groups.items()
            if g["mf"]
        }
        self._mf_offset = mf_offset
        self._par_offset = par_offset
        self._param_mf = np.array(param_mf, dtype=np.int64)
        self._param_input = np.array(param_input, dtype=np.int64)
        self._param_role = np.array(param_role, dtype=np.int64)
        n_rules = self._rules.shape[0]
        inc = np.zeros((n_rules, int(mf_offset[-1])))
        rows = np.arange(n_rules)
        for i in range(n_in):
            inc[rows, mf_offset[i] + self._rules[:, i]] = 1.0
        self._inc = inc
        self._inc_T = np.ascontiguousarray(inc.T)
        for a in (
            self._mf_offset,
            self._par_offset,
            self._param_mf,
            self._param_input,
            self._param_role,
            self._inc,
            self._inc_T,
        ):
            a.setflags(write=False)

    # ------------------------------------------------------------------ sizes and indices

    @property
    def mf_types(self) -> tuple[str, ...]:
        """MF type of each input."""
        return self._mf_types

    @property
    def n_mfs(self) -> tuple[int, ...]:
        """MFs per input."""
        return self._n_mfs

    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return len(self._mf_types)

    @property
    def n_rules(self) -> int:
        """Number of rules."""
        return int(self._rules.shape[0])

    @property
    def order(self) -> int:
        """Sugeno order (0 or 1)."""
        return self._order

    @property
    def rules(self) -> NDArray[np.int64]:
        """Rule list, shape (n_rules, n_inputs), read-only."""
        return self._rules

    @property
    def n_premise(self) -> int:
        """Length of the premise vector ``theta``."""
        return int(self._par_offset[-1])

    @property
    def consequent_shape(self) -> tuple[int, int]:
        """``(n_rules, n_inputs + 1)`` (first order) or ``(n_rules, 1)`` (zero order)."""
        return (self.n_rules, self.n_inputs + 1 if self._order == 1 else 1)

    @property
    def incidence(self) -> NDArray[np.float64]:
        """Rule-incidence matrix B, (n_rules, sum(n_mfs)): B[k, m] = 1 if rule k uses MF m."""
        return self._inc

    @property
    def mf_groups(
        self,
    ) -> dict[str, tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]]:
        """Per MF type present: ``(mf, col, par)``, the global MF index of each MF of that
        type, its input column, and the position of its first parameter in ``theta``."""
        return dict(self._groups)

    @property
    def parameter_offsets(self) -> NDArray[np.int64]:
        """Input ``i``'s premise parameters are ``theta[off[i]:off[i+1]]``."""
        return self._par_offset

    @property
    def parameter_input(self) -> NDArray[np.int64]:
        """Input index of each premise parameter, shape (n_premise,)."""
        return self._param_input

    @property
    def parameter_role(self) -> NDArray[np.int64]:
        """Role of each premise parameter -- 0 width (sigma, a), 1 bell exponent b, 2 centre c."""
        return self._param_role

    def split_premises(self, theta: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """``theta`` as per-input tables of shape (n_mfs[i], n_params) (copies)."""
        out = []
        for i, kind in enumerate(self._mf_types):
            a, b = self._par_offset[i], self._par_offset[i + 1]
            out.append(np.array(theta[a:b]).reshape(self._n_mfs[i], MF_TYPES[kind]))
        return out

    def check_premises(self, theta: NDArray[np.float64]) -> None:
        """Raise :class:`~hedgedyn.errors.InputError` unless ``theta`` is valid premises."""
        if np.shape(theta) != (self.n_premise,):
            raise InputError(
                f"premise vector must have shape ({self.n_premise},), got {np.shape(theta)}"
            )
        for i, (kind, p) in enumerate(
            zip(self._mf_types, self.split_premises(theta), strict=True)
        ):
            check_mf_params(kind, p, f"input {i}")

    # ------------------------------------------------------------------ layers

    def log_membership(
        self, X: NDArray[np.float64], theta: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Layer 1 in the log domain: ``log mu``, shape (N, sum(n_mfs)), MFs input by input.

        Parameters
        ----------
        X : ndarray, shape (N, n_inputs)
            Validated inputs.
        theta : ndarray, shape (n_premise,)
        """
        return self._layer_one(X, theta, None)

    def log_membership_derivatives(
        self, X: NDArray[np.float64], theta: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Layer 1 in the log domain and its derivatives.

        Returns
        -------
        logmu : ndarray, shape (N, sum(n_mfs))
            Log grades of every MF.
        dlog : ndarray, shape (N, n_premise)
            ``dlog[t, k]`` is the derivative, w.r.t. ``theta[k]``, of the log grade of the MF
            that parameter ``k`` belongs to (every parameter belongs to exactly one MF).
        """
        dlog = np.empty((X.shape[0], self.n_premise))
        return self._layer_one(X, theta, dlog), dlog

    def _layer_one(
        self,
        X: NDArray[np.float64],
        theta: NDArray[np.float64],
        dlog: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        logmu = np.empty((X.shape[0], int(self._mf_offset[-1])))
        if "gaussmf" in self._groups:
            mf, col, par = self._groups["gaussmf"]
            sigma, c = theta[par], theta[par + 1]
            z = (X[:, col] - c) / sigma
            logmu[:, mf] = -0.5 * z * z
            if dlog is not None:
                dlog[:, par] = z * z / sigma  # d log mu / d sigma
                dlog[:, par + 1] = z / sigma  # d log mu / d c
        if "gbellmf" in self._groups:
            mf, col, par = self._groups["gbellmf"]
            a, b, c = theta[par], theta[par + 1], theta[par + 2]
            dx = X[:, col] - c
            t = (dx / a) ** 2
            pos = t > 0.0
            logt = np.log(np.where(pos, t, 1.0))
            logu = np.where(pos, b * logt, -np.inf)  # log |(x-c)/a|^(2b)
            lm = -np.logaddexp(0.0, logu)  # log 1/(1+u)
            logmu[:, mf] = lm
            if dlog is not None:
                q = np.exp(logu + lm)  # u/(1+u), in [0, 1)
                dlog[:, par] = q * (2.0 * b / a)
                dlog[:, par + 1] = -q * logt
                # 2bq/(x-c), its limit 0 at x = c (b > 1/2; MATLAB also sets 0 there)
                dlog[:, par + 2] = np.where(pos, 2.0 * b * q / np.where(pos, dx, 1.0), 0.0)
        return logmu

    def log_strengths(self, logmu: NDArray[np.float64]) -> NDArray[np.float64]:
        """Layer 2 in the log domain, :math:`L_k = \\sum_i \\log\\mu_{i,j_{ki}}`, (N, n_rules)."""
        return logmu @ self._inc_T

    def normalized_strengths(self, logmu: NDArray[np.float64]) -> NDArray[np.float64]:
        """Layers 2-3: :math:`\\bar w = \\operatorname{softmax}(L)`, shape (N, n_rules)."""
        L = logmu @ self._inc_T
        L -= L.max(axis=1, keepdims=True)
        L[L < _LOG_TINY] = -np.inf
        np.exp(L, out=L)
        L /= L.sum(axis=1, keepdims=True)
        return L

    def rule_outputs(
        self, X: NDArray[np.float64], consequents: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Layer 4 before weighting: :math:`f_k(x)`, shape (N, n_rules)."""
        if consequents.shape[1] == 1:
            return np.broadcast_to(consequents[:, 0], (X.shape[0], consequents.shape[0]))
        return X @ consequents[:, :-1].T + consequents[:, -1]

    def forward(
        self,
        X: NDArray[np.float64],
        theta: NDArray[np.float64],
        consequents: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Layer 5, the network output :math:`o = \\sum_k \\bar w_k f_k`, shape (N,)."""
        wbar = self.normalized_strengths(self.log_membership(X, theta))
        return np.einsum("nr,nr->n", wbar, self.rule_outputs(X, consequents))

    def design_matrix(
        self,
        X: NDArray[np.float64],
        wbar: NDArray[np.float64],
        y: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """LSE regressors A, (N, n_rules * n_c): column ``k*n_c + m`` is ``wbar_k * xa_m``.

        ``xa = [x_1 .. x_n, 1]`` (first order, ``n_c = n + 1``) or ``[1]`` (zero order), so
        ``o = A @ consequents.ravel()``. With ``y`` the targets are appended as a last
        column. Returned in Fortran order, the layout LAPACK factorises in place.
        """
        N, R = wbar.shape
        n_c = self.consequent_shape[1]
        extra = 0 if y is None else 1
        B = np.empty((R * n_c + extra, N))
        wT = wbar.T
        if self._order == 1:
            B3 = B[: R * n_c].reshape(R, n_c, N)
            np.multiply(wT[:, None, :], X.T[None, :, :], out=B3[:, :-1, :])
            B3[:, -1, :] = wT
        else:
            B[:R] = wT
        if y is not None:
            B[-1] = y
        return B.T

    # ------------------------------------------------------------------ derivatives

    def strength_sensitivity(
        self, wbar: NDArray[np.float64], f: NDArray[np.float64], out: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """:math:`\\partial o / \\partial \\log\\mu_m` at fixed consequents, (N, sum(n_mfs)).

        With :math:`\\bar w = \\operatorname{softmax}(L)`, :math:`\\partial o/\\partial L_k =
        \\bar w_k (f_k - o)`; :math:`L_k` sums the log grades rule ``k`` uses, so the
        incidence matrix carries it to each MF.
        """
        return (wbar * (f - out[:, None])) @ self._inc

    def output_jacobian(
        self,
        dlog: NDArray[np.float64],
        wbar: NDArray[np.float64],
        f: NDArray[np.float64],
        out: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """:math:`\\partial o_t / \\partial\\theta_k` at fixed consequents, (N, n_premise)."""
        return self.strength_sensitivity(wbar, f, out)[:, self._param_mf] * dlog

    def premise_gradient(
        self,
        dlog: NDArray[np.float64],
        wbar: NDArray[np.float64],
        f: NDArray[np.float64],
        out: NDArray[np.float64],
        dE_do: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """:math:`\\partial E/\\partial\\theta = \\sum_t (\\partial E/\\partial o_t)
        (\\partial o_t/\\partial\\theta)`, back through layers 5..1, shape (n_premise,)."""
        D = dE_do[:, None] * self.strength_sensitivity(wbar, f, out)  # rows scale through @
        return np.einsum("nk,nk->k", D[:, self._param_mf], dlog)

    def design_jacobian_transpose(
        self,
        X: NDArray[np.float64],
        dlog: NDArray[np.float64],
        wbar: NDArray[np.float64],
        v: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """:math:`M_{jk} = \\sum_t (\\partial A_{tj}/\\partial\\theta_k)\\, v_t`, (n_cons, n_prem).

        The design matrix's derivative contracted with a vector ``v`` of length N (the
        variable-projection Jacobian needs it with ``v`` the residual). With
        :math:`\\partial\\bar w_{tk}/\\partial\\theta_p = \\bar w_{tk}\\,\\mathrm{dlog}_{tp}
        (B_{k,m(p)} - S_{t,m(p)})`, :math:`S = \\bar w B`, and :math:`A_{t,(k,c)} = \\bar
        w_{tk} xa_{tc}`:
        :math:`M = \\hat B \\circ (A^{\\T} V) - A^{\\T}(V \\circ S_{:,m})`, where
        :math:`V = v \\circ \\mathrm{dlog}` and :math:`\\hat B_{(k,c),p} = B_{k,m(p)}`.
        """
        A = self.design_matrix(X, wbar)
        V = v[:, None] * dlog
        S = (wbar @ self._inc)[:, self._param_mf]
        n_c = self.consequent_shape[1]
        B_hat = np.repeat(self._inc[:, self._param_mf], n_c, axis=0)
        return B_hat * (A.T @ V) - A.T @ (V * S)
