"""hedgedyn: dynamics and control of a 4-DOF valve-controlled hydraulic hedge-trimming arm.

The package rebuilds, checks and extends the system of Wang et al.'s paper
"Trajectory Tracking Control of a Manipulator Based on an Adaptive Neuro-Fuzzy
Inference System" (the *seed paper*): D-H kinematics and closed-form inverse
kinematics, quintic trajectories, Lagrangian rigid-body dynamics from a URDF
(Pinocchio), valve/cylinder/motor hydraulics coupled by virtual work (CasADi,
SUNDIALS IDAS), and the PID, fuzzy PID and ANFIS-PID trajectory-tracking
controllers compared in the paper's Table 1.

The names a user needs first::

    import hedgedyn as hd
    arm = hd.HydraulicArm.default()
    ctrl = hd.paper.controller("FPID", arm)
    res = hd.simulate(arm, ctrl, hd.paper.reference("top"),
                      x0=hd.paper.initial_state("top", arm))
    res.metrics().mae

All quantities are SI (m, rad, s, kg, N, Pa, m^3/s, V).
"""

from hedgedyn._native import exit_if_starting_command as _exit_if_starting_command

try:
    from hedgedyn import paper
    from hedgedyn._resources import urdf_path
    from hedgedyn._version import __version__
    from hedgedyn.anfis import Anfis
    from hedgedyn.errors import HedgedynError, InputError, SimulationError
    from hedgedyn.fmu import export_fmu
    from hedgedyn.fuzzy import read_fis, write_fis
    from hedgedyn.plant import HydraulicArm
    from hedgedyn.simulation import SimulationResult, simulate, simulate_open_loop
except KeyboardInterrupt:
    # Ctrl-C while the command starts: one line and 130; a script importing hedgedyn gets
    # the interrupt
    _exit_if_starting_command()
    raise

__all__ = [
    "Anfis",
    "HedgedynError",
    "HydraulicArm",
    "InputError",
    "SimulationError",
    "SimulationResult",
    "__version__",
    "export_fmu",
    "paper",
    "read_fis",
    "simulate",
    "simulate_open_loop",
    "urdf_path",
    "write_fis",
]
