"""The command line, ``skgranular``: ``simulate``, ``fit``, ``forecast``, ``reproduce``.

``main.py`` parses and dispatches, ``parser.py`` holds the flags and their help,
``commands.py`` what each subcommand does, ``_columns.py`` turns flags into columns.
"""

from skgranular.cli.commands import _MODEL_RECORD, FORCE_HINT, _load_model  # noqa: F401
from skgranular.cli.main import main
from skgranular.cli.parser import _parser  # noqa: F401
from skgranular.forecasting.persistence import MODEL_FORMAT  # noqa: F401 (the old module's)

__all__ = ["main"]
