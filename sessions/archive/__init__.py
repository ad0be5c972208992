"""The run archive: index database, campaigns, camera presets, run directories and their formats, exports.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.campaign`: Campaigns: a test matrix → an ordered checklist of runs, each structure run paired with its …
- :mod:`.export`: Export a run: one NetCDF file, a CSV of time series, a PNG figure, or a Rerun ``.rrd`` recording.
- :mod:`.journal`: Journaled, atomic writes: a run's ``journal.jsonl`` (what it stored) and atomic file writes.
- :mod:`.index`: The run archive index (SQLAlchemy 2): sessions, campaigns and runs.
- :mod:`.presets`: Camera presets of a session (``SessionRow.camera_presets``): what the Setup page saves, what a …
- :mod:`.rawstore`: Raw frames of a run in Zarr (v3): one chunk per frame per camera, lossless compression.
- :mod:`.reserve`: Space kept back in a run directory so that a run can still end properly when its disk fills up.
- :mod:`.run_files`: The files of one run directory, named in one place (every reader and writer of a run uses …
"""

__all__ = ["campaign", "export", "index", "journal", "presets", "rawstore", "reserve", "run_files"]
