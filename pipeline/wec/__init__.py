"""Floating bodies (thesis ch. 4): marker motion capture, rigid-body poses, WEC analyses.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.analysis`: Wave-energy-converter analyses (thesis §4.4): free decay, regular-wave response, power, sea …
- :mod:`.markers`: Sticker-marker motion capture with the stereo rig (thesis §4.1).
- :mod:`.motion_compare`: Comparison of a stereo-vision trace with a reference system's (Qualisys), thesis §4.4.1.
- :mod:`.rigid_body`: Rigid-body pose (6 DoF) from three or more markers, by the Kabsch / Umeyama least-squares fit.
"""

__all__ = ["analysis", "markers", "motion_compare", "rigid_body"]
