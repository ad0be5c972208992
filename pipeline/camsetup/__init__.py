"""Camera set-up assistance: exposure, focus, and the LED clock sync check.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.exposure`: Exposure and gain assistance: histogram, saturated fraction, and a suggested exposure.
- :mod:`.focus`: Focus assistance (thesis §2.2.3): variance of the Laplacian (eq. 2.13) and Sobel focus peaking …
- :mod:`.ledclock`: Decode the LED binary clock seen in a camera frame into a time (thesis §2.2.2 sync check).
"""

__all__ = ["exposure", "focus", "ledclock"]
