"""Floating-body runs (thesis ch. 4): tracks, QTM imports, alignment, RAO, power, figures.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.align`: Position traces of two motion-capture systems brought into one world frame (thesis §4.4.1, "align …
- :mod:`.compare`: One stereo trace against a reference system's (Qualisys), from files: the logic of ``tankside …
- :mod:`.figures`: Report figures of the WEC analyses (matplotlib, Agg; PNG or SVG by suffix, written atomically).
- :mod:`.power`: Absorbed power of a floating body (eq. 4.11–4.13) and the sea-state tables of §4.4.4 (Tables 4.1, …
- :mod:`.qtm`: Qualisys Track Manager (QTM) TSV exports: 3D marker files and 6DOF body files (``*_6D.tsv``), every …
- :mod:`.rao`: Regular-wave response of a floating body across a frequency sweep and damping configurations (§4.4.3).
- :mod:`.run_tracks`: Marker tracking of an archived run: what ``tankside wec track RUN_ID`` and the Review page use.
- :mod:`.traces`: One motion trace (time, value, unit) out of the files the WEC commands accept.
- :mod:`.tracks_nc`: TRACKS.nc: marker trajectories of a motion-capture run (written by ``tankside wec track``).
"""

__all__ = ["align", "compare", "figures", "power", "qtm", "rao", "run_tracks", "traces", "tracks_nc"]
