"""Generator of the docs' animation gallery: the arm under PID and ANFIS-PID, top case.

Runs the paper's PID and ANFIS-PID on the top case (Eq. 6, 10 s, the default engine, the same
set-up as ``hedgedyn table1``) and writes, through :func:`hedgedyn.paper.save_animations`
and :meth:`hedgedyn.simulation.SimulationResult.animate`:

- ``docs/reproduction/animation_top_PID.gif`` and ``animation_top_ANFIS-PID.gif`` (the
  reproduction page; 5 frames per second of playback at twice real time, 60 dpi, so each
  file stays small);
- ``docs/_static/animation_top_PID.png`` (the getting-started page): the PID run's frame
  where the cutter-bar tip is farthest from the reference's.

It prints, for each run, the largest distance of the tip from the reference's over the frames.

Usage::

    python benchmarks/gallery.py
"""

from __future__ import annotations

from pathlib import Path

import hedgedyn as hd
from hedgedyn.paper.animations import save_animations
from hedgedyn.simulation.animation import animation_frames

DOCS = Path(__file__).resolve().parent.parent / "docs"
FPS, SPEED, DPI = 5.0, 2.0, 60.0


def main() -> int:
    case = "top"
    arm = hd.HydraulicArm.default()
    tuned = hd.paper.base_gains(case, arm)
    ref, x0 = hd.paper.reference(case), hd.paper.initial_state(case, arm)
    runs = {}
    for name in ("PID", "ANFIS-PID"):
        ctrl = hd.paper.controller(name, arm, case=case, tuned=tuned)
        res = hd.simulate(arm, ctrl, ref, t_final=hd.paper.T_FINAL, x0=x0)
        if not res.success:
            raise RuntimeError(f"{name}: the run failed ({res.message}); nothing drawn")
        runs[name] = res
        af = animation_frames(res, fps=FPS, speed=SPEED)
        k = int(af.tip_error.argmax())
        print(
            f"{name}: the cutter-bar tip is at most {af.tip_error[k] * 1e3:.1f} mm from the "
            f"reference's (at t = {af.t[k]:.2f} s, over the {af.n_frames} frames)"
        )
    for path in save_animations(
        runs, DOCS / "reproduction", case=case, fps=FPS, speed=SPEED, dpi=DPI
    ):
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")
    png = runs["PID"].animate(DOCS / "_static" / f"animation_{case}_PID.png", dpi=80.0)
    print(f"wrote {png} ({png.stat().st_size / 1024:.0f} KiB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
