"""Package discovery of the ``tankside`` distribution; everything else lives in ``pyproject.toml``.

The top-level folders ``pipeline/``, ``drivers/``, ``sessions/`` and ``server/`` import as ``tankside.<folder>``
(``package_dir``); every folder with an ``__init__.py`` under them is found by ``find_packages``, so a new
sub-package needs no edit here. (``[tool.setuptools.packages.find]`` cannot add the ``tankside.`` prefix.)
"""

from setuptools import find_packages, setup

ROOTS = ("pipeline", "drivers", "sessions", "server")

setup(
    packages=[f"tankside.{root}" for root in ROOTS]
    + [f"tankside.{root}.{sub}" for root in ROOTS for sub in find_packages(root)],
    package_dir={f"tankside.{root}": root for root in ROOTS},
)
