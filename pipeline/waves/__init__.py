"""Water-wave analysis: dispersion, harmonic fits, RAO, reflection, separation, spectra, Stokes waves.

Modules (each imported where it is used, so importing the package stays cheap):

- :mod:`.dispersion`: Linear water-wave dispersion: wavenumber, phase and group celerity for a depth.
- :mod:`.harmonic`: Least-squares harmonic fit of regular waves, per node, over a time window.
- :mod:`.rao`: Wave-Surface RAO (thesis eq. 3.2): amplitude with a structure over amplitude without, per node.
- :mod:`.reflection`: Wall reflection in a short flume (thesis §2.3.3, eq. 2.26–2.41).
- :mod:`.separation`: Incident / reflected wave separation from virtual probes along the flume (linear waves).
- :mod:`.spectra`: Wave spectra: JONSWAP generator, random-phase synthesis and spectral parameters.
- :mod:`.stokes5`: Fifth-order Stokes waves after Fenton (1985), "A fifth-order Stokes theory for steady waves", J. …
- :mod:`.wavefronts`: Wavefronts: crest arrival time per node, local celerity along rows, linear-theory comparison.
"""

__all__ = ["dispersion", "harmonic", "rao", "reflection", "separation", "spectra", "stokes5", "wavefronts"]
