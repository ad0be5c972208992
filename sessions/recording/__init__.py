"""Recording a run: the sequence, its settings and limits (the run directory's formats are in ``sessions/archive``).

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.reflection_stop`: Stop a recording at the reflection-free time (``tankside record --duration reflection``).
- :mod:`.runner`: One call that records a run end to end: what ``tankside record`` and the Record page use.
- :mod:`.sequence`: The recording sequence of one run, on the real rig or its simulated twin.
- :mod:`.settings`: Settings of one recording and the measured rate limits the recorder enforces before it starts.
- :mod:`.sim_rig`: Adapters for recording on the simulated rig until the camera drivers land (issue 6).
"""

__all__ = ["reflection_stop", "runner", "sequence", "settings", "sim_rig"]
