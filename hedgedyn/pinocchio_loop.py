r"""The coupled arm with Pinocchio in the loop: the rigid-body term of Eq. (17) by Pinocchio.

:class:`hedgedyn.plant.HydraulicArm` embeds the rigid-body torques
:math:`M(\theta)\ddot\theta + C(\theta, \dot\theta)\dot\theta + G(\theta)` of Eq. (8) in its
DAE as the CasADi ``SX`` twin of the URDF model (:class:`hedgedyn.dynamics.SymbolicDynamics`).
This module runs the *same* plant with those torques computed by Pinocchio instead, so that the
symbolic path can be checked against Pinocchio on whole trajectories:

* :class:`RneaCallback` is a ``casadi.Callback`` evaluating Pinocchio's recursive Newton-Euler
  algorithm :math:`\tau = \mathrm{rnea}(q, v, a)`. Its Jacobian is Pinocchio's analytical
  derivative (``computeRNEADerivatives``: :math:`\partial\tau/\partial q`,
  :math:`\partial\tau/\partial v` and :math:`\partial\tau/\partial a = M(q)`), returned by a
  second Callback (:class:`RneaJacobianCallback`), so IDAS's Newton iterations get exact
  Jacobians without finite differences.
* :class:`PinocchioHydraulicArm` is a :class:`~hedgedyn.plant.HydraulicArm` whose DAE is built
  from ``MX`` symbols (a Callback cannot be called with ``SX``) and whose
  :meth:`~PinocchioHydraulicArm.rigid_inverse_dynamics` calls the Callback. Everything else
  (the actuators of :mod:`hedgedyn.hydraulic`, :meth:`~hedgedyn.plant.HydraulicArm.equilibrium`,
  the IDAS sampler, both cylinder models) is inherited; open-loop runs go through
  :func:`hedgedyn.simulation.simulate_open_loop` as for the symbolic arm.

The residual and its Jacobian then cross from C into Python on every evaluation, and the DAE
cannot be JIT-compiled (a Python callback has no C code), so this path is slower than the
symbolic one (``benchmarks/open_loop.py`` measures by how much); it is a check, not the
production path.

Units are Pinocchio's and the plant's: rad, rad/s, rad/s^2, N m.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from hedgedyn.dynamics import RigidBodyModel
from hedgedyn.errors import InputError, InputTypeError
from hedgedyn.hydraulic import ActuatorSet
from hedgedyn.params import HydraulicParams
from hedgedyn.plant import HydraulicArm, IdasOptions

__all__ = ["PinocchioHydraulicArm", "RneaCallback", "RneaJacobianCallback", "rnea_jacobian"]


def _model_of(model: pin.Model | RigidBodyModel) -> pin.Model:
    if isinstance(model, RigidBodyModel):
        return model.pinocchio_model  # a copy
    if isinstance(model, pin.Model):
        return pin.Model(model)
    raise InputTypeError(
        f"model must be a pinocchio.Model or a RigidBodyModel, got {type(model).__name__}"
    )


def _view(buf: memoryview | None, n: int) -> NDArray[np.float64]:
    """A float64 view of a CasADi buffer, or zeros for a structurally zero (null) input."""
    if buf is None:
        return np.zeros(n)
    return np.frombuffer(buf, dtype=np.float64)


def rnea_jacobian(
    model: pin.Model, data: pin.Data, q: ArrayLike, v: ArrayLike, a: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    r"""Pinocchio's analytical derivatives of :math:`\tau = \mathrm{rnea}(q, v, a)`.

    Parameters
    ----------
    model, data : pinocchio.Model, pinocchio.Data
        The model and a workspace of it.
    q, v, a : array_like, shape (nv,)
        Joint positions (rad), velocities (rad/s), accelerations (rad/s^2).

    Returns
    -------
    dtau_dq, dtau_dv, dtau_da : ndarray, shape (nv, nv)
        Fresh arrays (N m/rad, N m s/rad, kg m^2). ``dtau_da`` is the joint-space inertia
        :math:`M(q)`, made symmetric from its upper triangle: Pinocchio's ``crba`` fills only
        the upper triangle, and whether ``computeRNEADerivatives`` fills the lower one is not
        stated in its documentation (Pinocchio 4.1.0 returns it full for the hedge arm), so
        the lower triangle is rebuilt from the upper one and either convention gives the same
        matrix.
    """
    dq, dv, M = pin.computeRNEADerivatives(
        model,
        data,
        np.asarray(q, dtype=np.float64),
        np.asarray(v, dtype=np.float64),
        np.asarray(a, dtype=np.float64),
    )
    # The returned arrays are views of ``data`` (overwritten by the next call): copy them.
    upper = np.triu(M)
    return np.array(dq), np.array(dv), upper + np.triu(upper, 1).T


class RneaJacobianCallback(ca.Callback):
    r"""Jacobian of :class:`RneaCallback`: ``(q, v, a, out_tau) -> (jac_tau_q, jac_tau_v,
    jac_tau_a)``.

    CasADi's convention for a Function's Jacobian (CasADi >= 3.6): the inputs are the nominal
    inputs followed by the nominal outputs (here unused), the outputs are the blocks
    :math:`\partial\,\mathrm{out}_i/\partial\,\mathrm{in}_j`, output-major, named
    ``jac_<out>_<in>``. Built by :meth:`RneaCallback.get_jacobian`, which keeps it alive.

    Parameters
    ----------
    model : pinocchio.Model
        The model (not copied: owned by the :class:`RneaCallback`).
    name : str
        Function name CasADi asked for.
    inames, onames : sequence of str
        Input and output names CasADi asked for.
    opts : dict
        CasADi options passed by CasADi (e.g. ``derivative_of``).
    """

    def __init__(
        self,
        model: pin.Model,
        name: str,
        inames: Sequence[str],
        onames: Sequence[str],
        opts: dict[str, Any],
    ) -> None:
        ca.Callback.__init__(self)
        self._model = model
        self._data = model.createData()
        self._n = int(model.nv)
        self._inames = list(inames)
        self._onames = list(onames)
        self.construct(name, dict(opts))

    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 3

    def get_name_in(self, i: int) -> str:
        return self._inames[i]

    def get_name_out(self, i: int) -> str:
        return self._onames[i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._n, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._n, self._n)

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(
        self, arg: Sequence[memoryview | None], res: Sequence[memoryview | None]
    ) -> int:
        n = self._n
        blocks = rnea_jacobian(
            self._model, self._data, _view(arg[0], n), _view(arg[1], n), _view(arg[2], n)
        )
        for buf, block in zip(res, blocks, strict=True):
            if buf is not None:
                # CasADi stores dense matrices column-major.
                np.frombuffer(buf, dtype=np.float64)[:] = block.ravel(order="F")
        return 0


class RneaCallback(ca.Callback):
    r"""Pinocchio's RNEA as a CasADi Function: ``pinocchio_rnea(q, v, a) -> tau``.

    :math:`\tau = M(q)a + C(q, v)v + G(q)` (N m) for column vectors ``q, v, a`` of length
    ``nv``. Callable with numbers (``DM``, NumPy) and with ``MX`` symbols, so it can sit inside
    an ``MX`` graph integrated by IDAS. Its Jacobian (``has_jacobian``) is
    :class:`RneaJacobianCallback`: Pinocchio's analytical derivatives, not finite differences.

    Parameters
    ----------
    model : pinocchio.Model or RigidBodyModel
        The rigid-body model (copied, with its own ``pinocchio.Data`` workspace).
    name : str
        Function name (default ``"pinocchio_rnea"``).

    Notes
    -----
    CasADi keeps only weak references to Python callbacks: this object must outlive every
    Function built from it (:class:`PinocchioHydraulicArm` holds it, and the Jacobian
    callbacks it creates are held here). Not thread-safe (one workspace each).

    Examples
    --------
    >>> from hedgedyn.dynamics import RigidBodyModel
    >>> rnea = RneaCallback(RigidBodyModel.from_urdf())
    >>> tau = rnea([0, 2.1, -2.1, -1.1], [0, 0, 0, 0], [0, 0, 0, 0])  # gravity torques, DM
    """

    def __init__(self, model: pin.Model | RigidBodyModel, name: str = "pinocchio_rnea") -> None:
        ca.Callback.__init__(self)
        self._model = _model_of(model)
        self._data = self._model.createData()
        self._n = int(self._model.nv)
        self._jacobians: list[RneaJacobianCallback] = []  # strong references (see Notes)
        self.construct(name, {})

    @property
    def pinocchio_model(self) -> pin.Model:
        """The Pinocchio model evaluated (the callback's own copy)."""
        return self._model

    def get_n_in(self) -> int:
        return 3

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ("q", "v", "a")[i]

    def get_name_out(self, i: int) -> str:
        return "tau"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._n, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._n, 1)

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(
        self, arg: Sequence[memoryview | None], res: Sequence[memoryview | None]
    ) -> int:
        if res[0] is not None:
            n = self._n
            tau = pin.rnea(
                self._model, self._data, _view(arg[0], n), _view(arg[1], n), _view(arg[2], n)
            )
            np.frombuffer(res[0], dtype=np.float64)[:] = tau
        return 0

    def has_jacobian(self) -> bool:
        return True

    def get_jacobian(
        self, name: str, inames: Sequence[str], onames: Sequence[str], opts: dict[str, Any]
    ) -> RneaJacobianCallback:
        jac = RneaJacobianCallback(self._model, name, inames, onames, opts)
        self._jacobians.append(jac)
        return jac


class PinocchioHydraulicArm(HydraulicArm):
    r"""The coupled arm of Eq. (17) with Pinocchio's RNEA in the DAE (a slower check path).

    Same constructor and :meth:`default` as :class:`~hedgedyn.plant.HydraulicArm`; the DAE is
    built from ``MX`` symbols and its rigid-body term
    :math:`M(\theta)\ddot\theta + C\dot\theta + G` is :class:`RneaCallback`. The DAE residual
    and Jacobian are evaluated by Pinocchio through Python, and never JIT-compiled
    (:meth:`integrator` turns ``IdasOptions.jit="auto"`` off).

    Parameters
    ----------
    rigid_body : RigidBodyModel
        Rigid-body model of the arm; its Pinocchio model is evaluated in the loop.
    actuators : ActuatorSet
        One actuator per joint.
    params : HydraulicParams, optional
        The parameters the actuators were built from.

    Attributes
    ----------
    rnea : RneaCallback
        The Callback in the DAE (held here for the arm's lifetime: CasADi references Python
        callbacks weakly).

    Examples
    --------
    >>> arm = PinocchioHydraulicArm.default()  # or default(cylinder_model="two-chamber")
    >>> x0, u0 = arm.equilibrium([0.0, 2.1, -2.1, -1.1])
    >>> x1 = arm.sampler(0.01)(0.0, x0, u0, [0.0] * 4)  # one 10 ms sample held at rest
    """

    symbol_type = ca.MX

    def __init__(
        self,
        rigid_body: RigidBodyModel,
        actuators: ActuatorSet,
        *,
        params: HydraulicParams | None = None,
    ) -> None:
        if not isinstance(rigid_body, RigidBodyModel):
            raise InputTypeError(
                f"rigid_body must be a RigidBodyModel, got {type(rigid_body).__name__}"
            )
        # Created before the base constructor builds the DAE (which calls it) and held for the
        # arm's lifetime: CasADi references Python callbacks weakly.
        self.rnea = RneaCallback(rigid_body)
        super().__init__(rigid_body, actuators, params=params)

    @classmethod
    def from_arm(cls, arm: HydraulicArm) -> PinocchioHydraulicArm:
        """The same arm (rigid body, actuators, parameters) with Pinocchio in the loop."""
        if not isinstance(arm, HydraulicArm):
            raise InputTypeError(f"arm must be a HydraulicArm, got {type(arm).__name__}")
        return cls(arm.rigid_body, arm.actuators, params=arm.params)

    def rigid_inverse_dynamics(self, q: Any, qd: Any, qdd: Any) -> Any:
        r"""Rigid-body torques by Pinocchio: :class:`RneaCallback` called on ``MX`` symbols."""
        return self.rnea(q, qd, qdd)

    def integrator(
        self, dt: float, *, options: IdasOptions | None = None, parametric: bool = False
    ) -> ca.Function:
        """An IDAS integrator over ``dt`` (s), as :meth:`HydraulicArm.integrator`, without JIT.

        A DAE that calls Python cannot be compiled, so ``options.jit == "auto"`` is resolved to
        ``False`` here.

        Raises
        ------
        ValueError
            If ``options.jit`` is ``True``.
        """
        options = options or IdasOptions()
        if options.jit is True:
            raise InputError(
                "IdasOptions.jit=True cannot be honoured with Pinocchio in the loop: the DAE "
                "calls a Python callback, which has no C code to compile; use jit=False or 'auto'"
            )
        if options.jit == "auto":
            options = dataclasses.replace(options, jit=False)
        return super().integrator(dt, options=options, parametric=parametric)
