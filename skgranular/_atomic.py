"""Safe writes shared by every skgranular writer (private).

Three rules, one place:

* **atomic**: a writer writes to a temporary file in the destination's folder and the
  finished file is renamed into place (:func:`os.replace`), so an interrupted write
  (Ctrl-C, a kill) leaves either the old file or the complete new one, never a
  truncated one.  On an error or Ctrl-C the temporary file is removed; a process killed
  outright (SIGKILL) cannot clean up and may leave a hidden ``.<name>.tmp-*`` file
  beside the destination, which is never the destination itself.
* **no silent overwrite**: an existing file is replaced only when asked
  (``overwrite=True`` in the API, ``--force`` on the command line); the error names
  the path and says how to overwrite.
* **exact paths**: the file lands at the path named.  The temporary file keeps the
  destination's suffix, so writers that choose a format by suffix (matplotlib,
  joblib's compression) choose the destination's.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager, suppress

import numpy as np

__all__ = [
    "TEMP_MARKER",
    "atomic_path",
    "check_destination",
    "check_writable",
    "commit",
    "staged_folder",
]

#: Part of the name of every temporary file or folder (``.<name>.tmp-<random><suffix>``).
TEMP_MARKER = ".tmp-"

API_HINT = "pass overwrite=True"


def _check_flag(overwrite: object) -> bool:
    if not isinstance(overwrite, (bool, np.bool_)):
        raise TypeError(f"overwrite must be True or False, got {overwrite!r}.")
    return bool(overwrite)


#: The longest file name, in bytes, where the filesystem does not say (most allow 255).
DEFAULT_NAME_MAX = 255
#: Bytes of a temporary file's name besides the destination's (the dot, the marker, the
#: eight random characters of :func:`tempfile.mkstemp`).
_TEMP_EXTRA = 1 + len(".tmp-") + 8


def _name_max(folder: str) -> int:
    """The longest file name the filesystem of ``folder`` takes, in bytes."""
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (AttributeError, OSError, ValueError):  # no pathconf (Windows), or no answer
        return DEFAULT_NAME_MAX


def _temp_affixes(name: str, name_max: int) -> tuple[str, str]:
    """The prefix and suffix of the temporary file of ``name``: a hidden name beginning
    with (at most 100 characters of) the destination's, ending in its suffix (writers
    choose their format by it), short enough for the filesystem.  A suffix too long to
    fit is no format's and is left out."""
    suffix = os.path.splitext(name)[1]
    if len(os.fsencode(suffix)) + _TEMP_EXTRA > name_max:
        suffix = ""
    budget = name_max - _TEMP_EXTRA - len(os.fsencode(suffix))
    stem = name[:100]
    while stem and len(os.fsencode(stem)) > budget:  # characters may take several bytes
        stem = stem[:-1]
    return f".{stem}{TEMP_MARKER}", suffix


def _exists_message(path: str, hint: str) -> str:
    return f"{path!r} already exists; {hint} to replace it."


def check_destination(
    path: str | os.PathLike, overwrite: bool = False, *, hint: str = API_HINT
) -> str:
    """Check that a file may be written at ``path``; return the path as a string.

    Parameters
    ----------
    path : str or path-like
        The destination file.
    overwrite : bool, default=False
        Whether an existing file there may be replaced.
    hint : str, default="pass overwrite=True"
        How to overwrite, for the error message (the command line says ``use --force``).

    Returns
    -------
    str

    Raises
    ------
    FileExistsError
        When ``path`` exists and ``overwrite`` is False.
    IsADirectoryError
        When ``path`` names a folder.
    FileNotFoundError
        When the folder ``path`` would be written in does not exist.
    ValueError
        When ``path`` is empty, or its file name is longer than the filesystem takes.
    """
    overwrite = _check_flag(overwrite)
    path = os.fsdecode(path)
    if not path:
        raise ValueError("path must name a file, got ''.")
    if os.path.isdir(path) or path.endswith(("/", os.sep)):
        raise IsADirectoryError(f"path {path!r} names a folder; give the path of a file.")
    folder, name = os.path.split(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"the folder {folder!r} of path {path!r} does not exist.")
    size, name_max = len(os.fsencode(name)), _name_max(folder)
    if size > name_max:
        raise ValueError(
            f"path {path!r} has a file name of {size} bytes; its filesystem takes names of "
            f"at most {name_max}: choose a shorter name."
        )
    if not overwrite and os.path.lexists(path):
        raise FileExistsError(_exists_message(path, hint))
    return path


def check_writable(path: str | os.PathLike) -> None:
    """Check that the temporary file of a write to ``path`` can be made, by making one
    and removing it: a folder that refuses new files (its permissions, a read-only
    filesystem, ``/proc``) is an ``OSError`` naming ``path`` before any work, not after
    it.  Call it after :func:`check_destination`, which checks ``path`` itself."""
    path = os.fsdecode(path)
    target = os.path.realpath(path) if os.path.islink(path) else path
    folder, name = os.path.split(os.path.abspath(target))
    prefix, suffix = _temp_affixes(name, _name_max(folder))
    try:
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=folder)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise type(exc)(
            f"cannot write {path!r}: its folder {folder!r} takes no new file ({reason})."
        ) from None
    os.close(fd)
    with suppress(OSError):
        os.unlink(tmp)


def _default_mode(path: str) -> int:
    """Permissions for the new file: the old file's, or what ``open`` would give."""
    with suppress(OSError):
        return os.stat(path).st_mode & 0o7777
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _fsync(path: str) -> None:
    fd = os.open(path, os.O_RDWR)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def commit(tmp: str, path: str, overwrite: bool = False, *, hint: str = API_HINT) -> None:
    """Move the finished file ``tmp`` to ``path`` in one step (same folder).

    With ``overwrite=False`` the move never replaces a file: where the filesystem has
    hard links the new name is created with :func:`os.link`, which fails if ``path``
    appeared meanwhile, so there is no window between the check and the write.
    """
    if overwrite:
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise FileExistsError(_exists_message(path, hint)) from None
    except OSError:  # no hard links here (some FAT or network filesystems)
        if os.path.lexists(path):
            raise FileExistsError(_exists_message(path, hint)) from None
        os.replace(tmp, path)
        return
    os.unlink(tmp)


def _about(exc: OSError, path: str) -> OSError:
    """``exc`` naming the destination ``path`` (the user's) rather than a temporary file."""
    reason = exc.strerror or str(exc)
    return type(exc)(exc.errno, f"{reason}: cannot write {path!r}")


@contextmanager
def atomic_path(
    path: str | os.PathLike, overwrite: bool = False, *, hint: str = API_HINT
) -> Iterator[str]:
    """Write a file atomically: yield a temporary path beside ``path`` to write to.

    When the block ends normally the temporary file is flushed to disk and renamed
    to ``path``; when it raises (including ``KeyboardInterrupt``) the temporary file
    is removed and ``path`` is left as it was.

    Parameters
    ----------
    path : str or path-like
        The destination file; checked with :func:`check_destination` first.
    overwrite : bool, default=False
        Whether an existing file at ``path`` may be replaced.
    hint : str, default="pass overwrite=True"
        How to overwrite, for the error message.

    Yields
    ------
    str
        The temporary path, in the same folder and with the same suffix as ``path``.

    Examples
    --------
    >>> import os, tempfile
    >>> from skgranular._atomic import atomic_path
    >>> dest = os.path.join(tempfile.mkdtemp(), "notes.txt")
    >>> with atomic_path(dest) as tmp:
    ...     with open(tmp, "w") as fh:
    ...         _ = fh.write("complete")
    >>> open(dest).read(), os.listdir(os.path.dirname(dest))
    ('complete', ['notes.txt'])
    """
    path = check_destination(path, overwrite, hint=hint)
    target = os.path.realpath(path) if os.path.islink(path) else path
    folder, name = os.path.split(os.path.abspath(target))
    prefix, suffix = _temp_affixes(name, _name_max(folder))
    try:
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=folder)
    except OSError as exc:  # named after the destination, not the file it never made
        raise _about(exc, path) from None
    os.close(fd)
    try:
        os.chmod(tmp, _default_mode(target))
        yield tmp
        _fsync(tmp)
        try:
            commit(tmp, target, overwrite, hint=hint)
        except FileExistsError:
            raise
        except OSError as exc:
            raise _about(exc, path) from None
    except BaseException:
        with suppress(OSError):
            os.unlink(tmp)
        raise


@contextmanager
def staged_folder(
    folder: str | os.PathLike | None,
    names: Iterable[str],
    overwrite: bool = False,
    *,
    hint: str = API_HINT,
    last: Iterable[str] = (),
) -> Iterator[str | None]:
    """Write a set of files into ``folder`` together: all of them or none.

    Refuses at once, before any work, when ``folder`` already holds any of ``names``
    and ``overwrite`` is False.  Yields a hidden temporary folder inside ``folder`` to
    write the files in; when the block ends normally every file in it is moved into
    ``folder`` (those named in ``last`` last), and when it raises the temporary
    folder is removed and ``folder`` is left as it was.  ``folder=None`` yields None
    and does nothing.

    Parameters
    ----------
    folder : str or path-like or None
        The destination folder; created if missing.
    names : iterable of str
        The files the block will write, checked before it runs.
    overwrite : bool, default=False
        Whether existing files of those names may be replaced.
    hint : str, default="pass overwrite=True"
        How to overwrite, for the error message.
    last : iterable of str, default=()
        Files to move in after the others (results after the figures they describe).

    Yields
    ------
    str or None
    """
    overwrite = _check_flag(overwrite)
    if folder is None:
        yield None
        return
    folder = os.fsdecode(folder)
    os.makedirs(folder, exist_ok=True)
    existing = [n for n in names if os.path.lexists(os.path.join(folder, n))]
    if existing and not overwrite:
        raise FileExistsError(
            f"the folder {folder!r} already holds {', '.join(existing)}; {hint} to replace "
            "them, or choose another folder."
        )
    staging = tempfile.mkdtemp(prefix=f".staging{TEMP_MARKER}", dir=folder)
    try:
        yield staging
        written = sorted(os.listdir(staging))
        late = [n for n in last if n in written]
        for name in [n for n in written if n not in late] + late:
            src = os.path.join(staging, name)
            _fsync(src)
            commit(src, os.path.join(folder, name), overwrite, hint=hint)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
