"""Offline reconstruction of recorded or imported frames, and reprocessing archived runs.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.calib_images`: Calibration image sets from other people's tools: a folder of any image OpenCV reads (PNG, …
- :mod:`.frames`: Frame sources for offline reconstruction: folders of PNG/TIFF images or video files.
- :mod:`.offline`: Offline reconstruction of recorded frames into the run NetCDF (see …
- :mod:`.reprocess`: Re-run reconstruction over archived runs, one run per Dask task (LocalCluster by default).
"""

__all__ = ["calib_images", "frames", "offline", "reprocess"]
