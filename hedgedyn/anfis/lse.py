"""Least-squares consequents: the linear half of ANFIS learning (Jang 1993).

With the premise parameters fixed, the network output is linear in the consequent
parameters, :math:`o = A\\,\\theta` (:meth:`hedgedyn.anfis.layers.Structure.design_matrix`), so
the best consequents solve :math:`\\min_\\theta \\|A\\theta - y\\|_2`. This module solves it
by orthogonal factorisation, never by the normal equations: LAPACK ``dgelsy`` (QR with column
pivoting, the driver of ``scipy.linalg.lstsq(..., lapack_driver="gelsy")``; the minimum-norm
solution if :math:`A` is rank deficient) for small problems, blocked Householder QR (TSQR)
down to a small triangular problem for large ones.
"""

from __future__ import annotations

import functools
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hedgedyn.anfis.arrays import as_finite_matrix, as_finite_vector
from hedgedyn.anfis.layers import Structure
from hedgedyn.errors import NumericalError

__all__ = ["ParametrisedNetwork", "least_squares_consequents", "lstsq", "solve_consequents"]


@functools.cache
def _lapack() -> tuple[Any, Any, Any]:
    """LAPACK's ``dgelsy``, its workspace query and ``dgeqrf`` (SciPy's wrappers), loaded on
    first use so that ``import hedgedyn`` does not import ``scipy.linalg``."""
    from scipy.linalg import lapack

    return tuple(lapack.get_lapack_funcs(("gelsy", "gelsy_lwork", "geqrf"), (np.zeros(1),)))


#: Rows x columns of one TSQR block (float64 elements, ~1.5 MB). Assumed: sized to stay in
#: a core's L2 cache; on the development machine 10k x 148 took 38 ms in blocks of ~1300
#: rows against 62 ms for one LAPACK dgeqrf (single thread).
_TSQR_BLOCK_ELEMENTS = 196_608

_GELSY_LWORK: dict[tuple[int, int], int] = {}


class ParametrisedNetwork(Protocol):
    """What the training routines need of a network (:class:`hedgedyn.anfis.Anfis` has it)."""

    @property
    def structure(self) -> Structure: ...

    @property
    def premise_vector(self) -> NDArray[np.float64]: ...

    @property
    def consequents(self) -> NDArray[np.float64]: ...

    @property
    def n_inputs(self) -> int: ...

    @property
    def input_ranges(self) -> NDArray[np.float64]: ...

    def set_parameters(
        self,
        premise_vector: ArrayLike,
        consequents: ArrayLike,
        *,
        output_range: tuple[float, float] | None = None,
    ) -> None: ...


def lstsq(
    A: NDArray[np.float64], y: NDArray[np.float64], rcond: float | None = None
) -> NDArray[np.float64]:
    """Minimum-norm least squares by LAPACK ``dgelsy`` (QR with column pivoting).

    The routine of ``scipy.linalg.lstsq(..., lapack_driver="gelsy")``, called directly with a
    cached workspace size (Jang's Example 1 solves its 121 x 48 problem 250 times; the
    wrapper's overhead would dominate). ``A`` may be overwritten.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    y : ndarray, shape (m,)
    rcond : float, optional
        Relative cut-off of the rank decision (default: machine epsilon).

    Returns
    -------
    ndarray, shape (n,)
    """
    m, n = A.shape
    cond = np.finfo(np.float64).eps if rcond is None else float(rcond)
    key = (m, n)
    if key not in _GELSY_LWORK:
        work, info = _lapack()[1](m, n, 1, cond)
        if info != 0:
            raise NumericalError(f"dgelsy workspace query failed (info={info})")
        _GELSY_LWORK[key] = int(work)
    b = np.zeros(max(m, n))
    b[:m] = y
    jpvt = np.zeros(n, dtype=np.int32)
    _, x, _, _, info = _lapack()[0](A, b, jpvt, cond, _GELSY_LWORK[key], True, True)
    if info != 0:
        raise NumericalError(f"least-squares step failed: dgelsy info={info}")
    return x[:n]


def solve_consequents(
    structure: Structure,
    X: NDArray[np.float64],
    wbar: NDArray[np.float64],
    y: NDArray[np.float64],
    *,
    rcond: float | None = None,
    block_rows: int | None = None,
) -> NDArray[np.float64]:
    """Least-squares consequents (flat, length ``n_rules * n_c``) for fixed strengths ``wbar``.

    The augmented design matrix ``[A y]`` is factorised block by block with LAPACK
    ``dgeqrf`` (Householder QR, backward stable); the stacked triangular factors are
    factorised again (Demmel, Grigori, Hoemmen, Langou, "Communication-optimal parallel and
    sequential QR and LU factorizations", SIAM J. Sci. Comput. 34, 2012: TSQR). The result
    ``[R c; 0 rho]`` satisfies ``||A x - y||^2 = ||R x - c||^2 + rho^2``, so the small
    triangular problem ``min ||R x - c||`` has the same solutions; it is solved by
    :func:`lstsq` (``dgelsy``), which also gives the minimum-norm solution when ``A`` is
    rank deficient. Problems of at most ``block_rows`` rows go to ``dgelsy`` directly.

    Parameters
    ----------
    structure : Structure
    X : ndarray, shape (N, n_inputs)
    wbar : ndarray, shape (N, n_rules)
        Normalised firing strengths (:meth:`Structure.normalized_strengths`).
    y : ndarray, shape (N,)
    rcond : float, optional
        Rank cut-off of ``dgelsy``.
    block_rows : int, optional
        Rows per TSQR block (default: about 1.5 MB of float64 per block).
    """
    n_samples = X.shape[0]
    n = structure.n_rules * structure.consequent_shape[1]
    rows = block_rows or max(2 * (n + 1), _TSQR_BLOCK_ELEMENTS // (n + 1))
    if n_samples <= rows:
        return lstsq(structure.design_matrix(X, wbar), y, rcond)
    lwork = 64 * (n + 1)
    tri = []
    for s in range(0, n_samples, rows):
        block = structure.design_matrix(X[s : s + rows], wbar[s : s + rows], y[s : s + rows])
        qr, _, _, info = _lapack()[2](block, lwork=lwork, overwrite_a=True)
        if info != 0:
            raise NumericalError(f"least-squares step failed: dgeqrf info={info}")
        tri.append(np.triu(qr[: n + 1]))
    S = np.vstack(tri)
    while S.shape[0] > n + 1:
        parts = []
        for s in range(0, S.shape[0], rows):
            qr, _, _, info = _lapack()[2](
                np.asfortranarray(S[s : s + rows]), lwork=lwork, overwrite_a=True
            )
            if info != 0:
                raise NumericalError(f"least-squares step failed: dgeqrf info={info}")
            parts.append(np.triu(qr[: n + 1]))
        S = np.vstack(parts)
        if len(parts) == 1:
            break
    R = S[: n + 1]
    return lstsq(np.asfortranarray(R[:n, :n]), np.ascontiguousarray(R[:n, n]), rcond)


def least_squares_consequents(
    net: ParametrisedNetwork, X: ArrayLike, y: ArrayLike, *, rcond: float | None = None
) -> NDArray[np.float64]:
    """Consequent parameters minimising the squared error with the premises fixed.

    Solves :math:`\\min_\\theta \\|A\\theta - y\\|_2` (:func:`solve_consequents`; the
    minimum-norm solution if :math:`A` is rank deficient, e.g. fewer samples than consequent
    parameters or a constant input). Does not modify ``net``.

    Parameters
    ----------
    net : Anfis
    X : array_like, shape (N, n_inputs)
    y : array_like, shape (N,)
    rcond : float, optional
        Relative cut-off of the rank decision (default: machine precision, SciPy's
        default).

    Returns
    -------
    ndarray, shape of ``net.consequents``
    """
    s = net.structure
    Xa = as_finite_matrix(X, s.n_inputs, "X")
    ya = as_finite_vector(y, Xa.shape[0], "y")
    wbar = s.normalized_strengths(s.log_membership(Xa, net.premise_vector))
    return solve_consequents(s, Xa, wbar, ya, rcond=rcond).reshape(s.consequent_shape)
