"""The ``skgranular`` command line (also ``python -m skgranular``): parse, dispatch, and
turn every error into one line and an exit code."""

from __future__ import annotations

import pickle
import sys
import zipfile
from collections.abc import Sequence

from skgranular.cli.parser import _parser

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        # every output is written under a temporary name and renamed only when complete,
        # so an interruption leaves no partial file behind
        print(f"skgranular {args.command}: interrupted; no partial output written", file=sys.stderr)
        return 130
    except _FILE_ERRORS as exc:
        # readers turn malformed files into ValueErrors naming the file; EOFError,
        # KeyError, zipfile.BadZipFile and pickle.UnpicklingError are a safety net
        message = str(exc)
        if not isinstance(exc, (ValueError, TypeError, RuntimeError, OSError)):
            message = f"{type(exc).__name__}: {message}"
        print(f"skgranular {args.command}: error: {_one_line(message)}", file=sys.stderr)
        return 2


def _one_line(message: str) -> str:
    return " ".join(part.strip() for part in message.splitlines() if part.strip())


_FILE_ERRORS = (
    ValueError,
    TypeError,
    RuntimeError,
    OSError,
    EOFError,
    KeyError,
    zipfile.BadZipFile,
    pickle.UnpicklingError,
)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
