"""Recording a run: the sequence, its settings and limits, raw frames, the journal.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.journal`: Journaled, atomic writes: what a run has flushed survives a crash, and nothing looks complete …
- :mod:`.rawstore`: Raw frames of a run in Zarr (v3): one chunk per frame per camera, lossless compression chosen …
- :mod:`.reserve`: Space kept back in a run directory so that a run can still end properly when its disk fills up.
- :mod:`.reflection_stop`: Stop a recording at the reflection-free time (``tankside record --duration reflection``).
- :mod:`.runner`: One call that records a run end to end: what ``tankside record`` and the Record page use.
- :mod:`.sequence`: The recording sequence of one run, on the real rig or its simulated twin.
- :mod:`.settings`: Settings of one recording and the measured rate limits the recorder enforces before it starts.
- :mod:`.sim_rig`: Adapters for recording on the simulated rig until the camera drivers land (issue 6).
"""

__all__ = ["journal", "rawstore", "reflection_stop", "reserve", "runner", "sequence", "settings", "sim_rig"]
