"""One lock for every NetCDF call in the process.

The netCDF-C and HDF5 libraries inside the netCDF4 wheels are not thread-safe, and netCDF4-python releases
the GIL during I/O: two threads touching *any* NetCDF files at once (the station's request threads drawing
maps, a recording's surface writer, a tracking job writing tracks.nc) can crash the whole process with a
segmentation fault (Unidata/netcdf4-python#1405, pydata/xarray#9779).  Every open, read, write and close
of a NetCDF file in Tankside holds :data:`NC_LOCK` (re-entrant, so nested helpers may take it again).
Whole-process parallelism (Dask workers, ``tankside reprocess --workers``) runs in separate processes and
is not affected.
"""

from __future__ import annotations

import threading

NC_LOCK = threading.RLock()
