"""The run archive: index database, campaigns, camera presets, run directories, exports.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.campaign`: Campaigns: a test matrix → an ordered checklist of runs, each structure run paired with its …
- :mod:`.export`: Export a run: one NetCDF file, a CSV of time series, a PNG figure, or a Rerun ``.rrd`` recording.
- :mod:`.index`: The run archive index (SQLAlchemy 2): sessions, campaigns and runs.
- :mod:`.presets`: Camera presets of a session (``SessionRow.camera_presets``): what the Setup page saves, what a …
- :mod:`.run_files`: The files of one run directory, named in one place (every reader and writer of a run uses …
"""

__all__ = ["campaign", "export", "index", "presets", "run_files"]
