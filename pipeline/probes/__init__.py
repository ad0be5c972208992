"""Wave probes: calibration fits of probe reading against water level.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.calibration`: Wave-probe calibration: a straight-line fit of probe reading against water level, with history.
"""

__all__ = ["calibration"]
