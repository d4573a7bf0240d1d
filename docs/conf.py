"""Sphinx configuration of the skgranular documentation."""

import os
import sys
import warnings

import skgranular


def _short_warning(message, category, filename, lineno, line=None):
    """A warning as the gallery prints it: the script's or module's name alone, no folder
    of the machine that built the pages, and no source line."""
    return f"{os.path.basename(filename)}:{lineno}: {category.__name__}: {message}\n"


warnings.formatwarning = _short_warning

# docs/_ext: results_tables, the tables printed from the committed results files
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "_ext"))

project = "skgranular"
author = "skgranular developers"
release = skgranular.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    # MathJax from the package's own copy, served beside the pages, so the math renders
    # with no network connection (sphinx.ext.mathjax alone fetches it from a CDN)
    "sphinx-mathjax-offline",
    "sphinx.ext.intersphinx",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "results_tables",
]

autosummary_generate = True
# the metadata-routing setters and mixin methods scikit-learn adds to every estimator
# are documented by scikit-learn; their docstrings cite its own glossary.  Inherited
# members (the regressor's R^2 score) stay out; every class's own methods, such as
# CollapseForecaster.score (eq. 18), are documented.
autodoc_default_options = {
    "members": True,
    "inherited-members": False,
    "exclude-members": "set_fit_request, set_score_request, set_predict_request, "
    "set_transform_request, set_output, fit_transform",
}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False

intersphinx_mapping = {}

# the gallery's scripts run at the sizes they state, in CI too (each keeps its own small)
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
}

html_theme = "pydata_sphinx_theme"
html_title = "skgranular"
html_static_path = []
templates_path = ["_templates"]
exclude_patterns = ["_build"]
nitpicky = False
os.environ.setdefault("MPLBACKEND", "Agg")
