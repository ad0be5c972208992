"""HTTP routes of the station's pages (one module per page or resource) and the JSON they serve.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.auth`: ``/api/login``, ``/api/logout``, ``/api/me`` and the public ``/api/health``.
- :mod:`.camera_presets`: Camera presets of a session for the Setup page: save what the cameras report, apply it back.
- :mod:`.cameras`: Camera routes for the Setup page: state, settings (control lease), peaking, sync check, live …
- :mod:`.control`: Control routes: the lease, the emergency stop, device re-arm and device health.
- :mod:`.pages`: The web shell's pages and assets from ``web/`` (plain HTML, JS and CSS), and the third-party …
- :mod:`.probes`: Probes page API: the auto-calibration wizard and each probe's calibration history.
- :mod:`.record`: Routes of the Record page: start/stop a recording on the station's rig, campaigns, reprocessing …
- :mod:`.records`: Accounts (admin), audit log, comments, effective configuration and archive files.
- :mod:`.runs`: Routes of the Archive and Review pages; the Record page's (:mod:`tankside.server.routes.record`) …
- :mod:`.track_analysis`: JSON of the motion-capture routes (:mod:`tankside.server.routes.tracks`): trajectories, …
- :mod:`.track_compare`: JSON of ``POST /api/runs/{id}/tracks/compare``: a run's marker tracks against an uploaded …
- :mod:`.tracks`: Routes of the Review page's motion-capture panel: raw frames, first-pair candidates, marker …
- :mod:`.wave_preview`: What the Wavemaker page plots: plunger motion, the planned steps and the predicted wave.
- :mod:`.wave_request`: A waveform request from the Wavemaker page → trajectory → checked step plan (or the refusal).
- :mod:`.wavemaker`: Wavemaker page API: limits, planning as the user types, custom CSV upload, arm / start / stop.
"""

__all__ = [
    "auth",
    "camera_presets",
    "cameras",
    "control",
    "pages",
    "probes",
    "record",
    "records",
    "runs",
    "track_analysis",
    "track_compare",
    "tracks",
    "wave_preview",
    "wave_request",
    "wavemaker",
]
