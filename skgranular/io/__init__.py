"""Data in and out: profile files (CSV and ``.npz``), DEM particles, denoising.

- ``profiles.py``: :func:`load_profiles` and :func:`scale_to_model` (over
  ``_profile_files.py``, the checked readers);
- ``writing.py``: :func:`save_profiles`;
- ``dem.py``: discs to depth-averaged profiles, the shipped DEM collapses;
- ``denoise.py``: mass-exact smoothing of measured profiles.

A new file format is a reader in ``_profile_files.py`` and a branch of :func:`load_profiles`.
"""

from skgranular.io.dem import load_dem_collapses, particles_to_profiles
from skgranular.io.denoise import smooth_profiles
from skgranular.io.profiles import load_profiles, scale_to_model
from skgranular.io.writing import save_profiles

__all__ = [
    "load_dem_collapses",
    "load_profiles",
    "particles_to_profiles",
    "save_profiles",
    "scale_to_model",
    "smooth_profiles",
]
