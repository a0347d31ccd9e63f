"""Importers: other gloves' and data sets' recordings -> the interchange format.

west: the West & Hogan CyberGlove reach-to-grasp data set (.mat cell arrays), segmented into
trials. generic: any .csv or .mat recording, by a TOML map of columns to canonical joints.
matfile: reading one variable of a .mat file, bounded.
"""

from glovesim.importers.generic import import_generic, load_column_map
from glovesim.importers.west import import_west

__all__ = ["import_generic", "import_west", "load_column_map"]
