"""Run products on disk: NetCDF readers and writers, wave analyses, figures.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.datasets`: NetCDF readers and writers for reconstructed runs and wave-analysis products.
- :mod:`.figures`: Report figures of wave-analysis products (matplotlib figures without pyplot; PNG or SVG by file …
- :mod:`.nc_lock`: One lock for every NetCDF call in the process.
- :mod:`.surface_nc`: NetCDF4 file of a reconstructed run: raw grid-point positions over time.
- :mod:`.wave_analysis`: Run-level wave analyses: file in, product dataset out (used by the CLI, the web and the …
- :mod:`.wave_series`: A plain elevation time series from a CSV file (a wave probe, a buoy, a validation record): …
"""

__all__ = ["datasets", "figures", "nc_lock", "surface_nc", "wave_analysis", "wave_series"]
