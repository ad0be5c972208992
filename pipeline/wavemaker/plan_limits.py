"""The check every wavemaker plan passes before anything is sent: micro-step size, step rate, travel.

:func:`check_plan` is pure (a :class:`~.step_schedule.StepPlan` against a :class:`~.rig.WavemakerRig`):
the driver calls it before streaming, the recorder and the pages before they store or arm a plan.
"""

from __future__ import annotations

import math

import numpy as np
from tankside.pipeline.errors import PlanLimitError
from tankside.pipeline.wavemaker.rig import WavemakerRig
from tankside.pipeline.wavemaker.step_schedule import StepPlan


def check_plan(plan: StepPlan, rig: WavemakerRig, rate_what: str = "step rate") -> None:
    """Refuse a plan (read from a file, say) that does not fit this rig, before anything is sent."""
    if not math.isclose(plan.step_mm, rig.step_mm, rel_tol=1e-12):
        raise PlanLimitError(
            "microstepping",
            plan.step_mm,
            rig.step_mm,
            "mm/step",
            0.0,
            "plan micro-step size (made for another micro-stepping or lead)",
        )
    if plan.t_us.size == 0:
        return
    moving = plan.steps > 0
    fast = np.nonzero(moving & (plan.interval_us * rig.max_step_rate_hz < 1e6))[0]
    if fast.size:
        i = int(fast[0])
        raise PlanLimitError(
            "max_step_rate_hz",
            1e6 / plan.interval_us[i],
            rig.max_step_rate_hz,
            "Hz",
            float(plan.t_us[i] - plan.interval_us[i] * (plan.steps[i] - 1)) / 1e6,
            rate_what,
        )
    pos_mm = plan.position_steps * plan.step_mm
    for name, bad, limit in (
        ("travel_max_mm", pos_mm > rig.travel_max_mm + 1e-12, rig.travel_max_mm),
        ("travel_min_mm", pos_mm < rig.travel_min_mm - 1e-12, rig.travel_min_mm),
    ):
        idx = np.nonzero(bad)[0]
        if idx.size:
            i = int(idx[0])
            raise PlanLimitError(name, float(pos_mm[i]), limit, "mm", float(plan.t_us[i]) / 1e6, "plunger position")
