"""Benchmarks of reconstruction, marker tracking and recording on the virtual flume.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.markers`: ``tankside bench markers``: marker-tracking speed and accuracy on the virtual flume's full rig.
- :mod:`.reconstruct`: ``tankside bench reconstruct``: speed and accuracy of the reconstruction on the virtual flume.
- :mod:`.record`: Recording benchmark: how fast this station can store a stereo run, and its memory.
"""

__all__ = ["markers", "reconstruct", "record"]
