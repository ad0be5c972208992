"""Stereo reconstruction: camera model, dot detection, grid indexing, triangulation, elevation.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.camera`: Pinhole camera model and the stereo rig that holds two of them.
- :mod:`.detection`: Sub-pixel detection of projected dots (thesis §2.6, replacing the circular Hough transform).
- :mod:`.elevation`: Surface elevation η from reconstructed points, at each node's mean horizontal position.
- :mod:`.fill`: Missing-dot filling for display (thesis §2.4.2, eq. 2.37).
- :mod:`.grid`: Give every detected dot the (row, col) of the projected grid (thesis §2.6, made rotation- and …
- :mod:`.hough`: Baseline dot detector: OpenCV's circular Hough transform, the thesis' method (§2.6, eq. 2.34–2.36).
- :mod:`.kernels`: Compiled kernels of the reconstruction's per-frame hot path (numba; compiled on first use, …
- :mod:`.reconstruction`: Frame pair → 3D grid points: detect both → index → triangulate, tracking dots through a run.
- :mod:`.triangulation`: Triangulation of matched image points from two or more calibrated cameras (thesis §2.1, …
- :mod:`.validation_metrics`: Validation metrics of the reconstruction (thesis §2.5): still-water flatness and …
"""

__all__ = [
    "camera",
    "detection",
    "elevation",
    "fill",
    "grid",
    "hough",
    "kernels",
    "reconstruction",
    "triangulation",
    "validation_metrics",
]
