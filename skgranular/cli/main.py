"""The ``skgranular`` command line (also ``python -m skgranular``): parse, dispatch, and
turn every error into one line and an exit code."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from skgranular.cli._interrupt import checkpoint, forget, handling_interrupts, received
from skgranular.cli.parser import _parser

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (a parse error exits with 2).

    Ctrl-C at any instant, while the parser is built, a command imports its numerics or
    it works, is one line and exit status 130 (``_interrupt.py``).
    """
    command = None
    try:
        with handling_interrupts():
            args = _parser().parse_args(argv)
            command = args.command
            code = _run(args)
            checkpoint()  # a Ctrl-C lost on the way ends the command as one
            return code
    except KeyboardInterrupt:
        # every output is written under a temporary name and renamed only when complete,
        # so an interruption leaves no partial file behind
        prog = "skgranular" if command is None else f"skgranular {command}"
        print(f"{prog}: interrupted; no partial output written", file=sys.stderr)
        forget()
        return 130


def _run(args) -> int:
    import pickle
    import zipfile

    try:
        return args.func(args)
    except Exception as exc:
        if received():  # what followed Ctrl-C (numpy's import makes it an ImportError)
            raise KeyboardInterrupt from None
        # readers turn malformed files into ValueErrors naming the file; EOFError,
        # KeyError, zipfile.BadZipFile and pickle.UnpicklingError are a safety net
        safety_net = (EOFError, KeyError, zipfile.BadZipFile, pickle.UnpicklingError)
        if isinstance(exc, (ValueError, TypeError, RuntimeError, OSError)):
            message = str(exc)
        elif isinstance(exc, safety_net):
            message = f"{type(exc).__name__}: {exc}"
        else:
            raise
        print(f"skgranular {args.command}: error: {_one_line(message)}", file=sys.stderr)
        return 2


def _one_line(message: str) -> str:
    return " ".join(part.strip() for part in message.splitlines() if part.strip())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
