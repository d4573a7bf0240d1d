"""The package version, at the bottom of the package so that any module may record it
(a file's writer, a model file's header) without importing the package root."""

__version__ = "0.1.0"
