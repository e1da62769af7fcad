"""The seed paper: its published numbers, cases, controllers, Table 1 and figures.

>>> import hedgedyn as hd
>>> arm = hd.HydraulicArm.default()                         # doctest: +SKIP
>>> ctrl = hd.paper.controller("FPID", arm)                 # doctest: +SKIP
>>> res = hd.simulate(arm, ctrl, hd.paper.reference("top"),
...                   x0=hd.paper.initial_state("top", arm))  # doctest: +SKIP

- :mod:`~hedgedyn.paper.data`: Table 1, the ratios its text quotes, the defaults of its runs
  (:data:`DT` = 1 ms, :data:`T_FINAL` = 10 s, :data:`CASES`, :data:`CONTROLLERS`);
- :mod:`~hedgedyn.paper.trajectories`: Eq. (6)-(7) and the audit of their printed
  coefficients;
- :mod:`~hedgedyn.paper.cases`: reference, initial state and base gains of a case;
- :mod:`~hedgedyn.paper.controllers`: PID, FPID and ANFIS-PID as Table 1 configures them;
- :mod:`~hedgedyn.paper.anfis`: the shipped ANFIS-PID networks and their training;
- :mod:`~hedgedyn.paper.table1`: Table 1 ours beside the paper's;
- :mod:`~hedgedyn.paper.calibration`: the unstated PID gains fitted to the paper's PID row,
  its other rows predicted;


- :mod:`~hedgedyn.paper.extended`: Table 1 extended with FF+PID and NMPC, and the model-error
  table;
- :mod:`~hedgedyn.paper.figures`: Figures 10 and 11;
- :mod:`~hedgedyn.paper.animations`: an animation of the arm per controller
  (``hedgedyn table1 --animate DIR``).
"""

from hedgedyn.paper.anfis import DEFAULT_SOURCE, anfis_pid_schedule, train_networks
from hedgedyn.paper.animations import save_animations
from hedgedyn.paper.calibration import calibrate, calibration_study
from hedgedyn.paper.cases import INITIAL_STATES, base_gains, initial_state, reference
from hedgedyn.paper.controllers import controller
from hedgedyn.paper.data import (
    CASES,
    CONTROLLERS,
    DT,
    PID_TRACKING_TIMES,
    T_FINAL,
    TABLE1,
    TABLE1_RATIOS_TEXT,
)
from hedgedyn.paper.extended import (
    EXTENDED_CONTROLLERS,
    MODEL_ERRORS,
    ModelError,
    extended_controller,
    format_extended,
    format_model_error,
    run_extended,
    run_model_error,
)
from hedgedyn.paper.figures import figure10, figure11, save_figures
from hedgedyn.paper.table1 import Table1Result, format_table, run_table1, to_json, write_json
from hedgedyn.paper.trajectories import PAPER_TYPOS, paper_trajectory

__all__ = [
    "CASES",
    "CONTROLLERS",
    "DEFAULT_SOURCE",
    "DT",
    "EXTENDED_CONTROLLERS",
    "INITIAL_STATES",
    "MODEL_ERRORS",
    "PAPER_TYPOS",
    "PID_TRACKING_TIMES",
    "TABLE1",
    "TABLE1_RATIOS_TEXT",
    "T_FINAL",
    "ModelError",
    "Table1Result",
    "anfis_pid_schedule",
    "base_gains",
    "calibrate",
    "calibration_study",
    "controller",
    "extended_controller",
    "figure10",
    "figure11",
    "format_extended",
    "format_model_error",
    "format_table",
    "initial_state",
    "paper_trajectory",
    "reference",
    "run_extended",
    "run_model_error",
    "run_table1",
    "save_animations",
    "save_figures",
    "to_json",
    "train_networks",
    "write_json",
]
