"""Datasets shipped with skgranular: ``dem/``, 2D DEM column collapses
(:mod:`skgranular.io.dem`)."""
