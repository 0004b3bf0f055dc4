"""Behavior catalogs: the robot's action space (the paper's Table 5) as validated data files.

Two catalogs ship with the package, ``simulation`` (experiment 2(a), seven activities) and ``real``
(experiment 2(b), six behaviors). A user can pass a catalog file of their own with the same fields.
"""

from hredm.catalogs.loader import Behavior, Catalog, available_catalogs, load_catalog

__all__ = ["Behavior", "Catalog", "available_catalogs", "load_catalog"]
