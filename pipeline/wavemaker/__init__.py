"""The plunger wavemaker: waveforms, paddle-to-wave transfer, step schedules and their limits.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.plan_limits`: The check every wavemaker plan passes before anything is sent: micro-step size, step rate, …
- :mod:`.plunger_transfer`: Paddle-to-wave transfer of the wedge plunger: wave height H per plunger stroke S.
- :mod:`.rig`: The wavemaker rig: drive geometry and the limits every plan is checked against.
- :mod:`.step_schedule`: Exact step schedules for the stepper plunger, and the limit checks that guard them.
- :mod:`.step_segments`: Step segments of rig-controller protocol v2: a cubic step-time law per segment, in fixed …
- :mod:`.waveforms`: Plunger trajectories x(t) for the wavemaker (mm, s; x = 0 at motion start, positive = plunger …
"""

__all__ = ["plan_limits", "plunger_transfer", "rig", "step_schedule", "step_segments", "waveforms"]
