"""The command line, ``skgranular``: ``simulate``, ``fit``, ``forecast``, ``reproduce``.

``main.py`` parses and dispatches; ``_columns.py`` turns flags into columns.
"""

from skgranular.cli.main import _MODEL_RECORD, FORCE_HINT, _load_model, _parser, main  # noqa: F401
from skgranular.forecasting.persistence import MODEL_FORMAT  # noqa: F401 (the old module's)

__all__ = ["main"]
