"""The command line, ``skgranular``: ``simulate``, ``fit``, ``forecast``, ``reproduce``.

``main.py`` parses and dispatches, ``parser.py`` holds the flags and their help,
``commands.py`` what each subcommand does, ``_columns.py`` turns flags into columns.
"""

from skgranular.cli.commands import FORCE_HINT, _load_model  # noqa: F401 (the old module's)
from skgranular.cli.main import main
from skgranular.cli.parser import _parser  # noqa: F401

__all__ = ["main"]

#: The old module's constants, by their names there and in the model files' module.
_FROM_PERSISTENCE = {"MODEL_FORMAT": "MODEL_FORMAT", "_MODEL_RECORD": "MODEL_RECORD"}


def __getattr__(name: str):
    # read from the model files' module when first asked for: importing the command line
    # imports no numerics until a command runs
    if name in _FROM_PERSISTENCE:
        from skgranular.forecasting import persistence

        return getattr(persistence, _FROM_PERSISTENCE[name])
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
