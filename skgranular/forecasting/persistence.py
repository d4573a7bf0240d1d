"""Model files: a fitted forecaster or ensemble written to disk and read back.

Two formats, told apart by their content, whatever the file is called:

- ``"npz"`` (the default): one ``.npz`` archive of plain arrays and a JSON record of the
  object tree, read with ``allow_pickle=False``.  Loading one runs no code from the file:
  it builds only the classes of an allow-list (skgranular's and scikit-learn's
  estimators, skgranular's value types, numpy's ``RandomState``, and frameworks
  registered with :func:`~skgranular.learning.frameworks.register_framework`), fills
  their attributes and nothing more, and imports no module the file names.  It holds
  every model skgranular fits; a model with parts it cannot hold (a guard function in
  ``extra_guards``, an estimator from another library) is refused with the path of the
  part, and can be written as a pickle instead.  A cache folder (the ``memory``
  parameter of a forecaster or a pipeline) is written as it is but not restored: it
  loads as None, with a warning, since the pickles in a cache run code when read and
  the file must not choose where a later ``fit`` or ``score`` reads them from.
- ``"pickle"`` (by explicit choice only): joblib's pickle, which holds anything, and runs
  the code it holds when loaded; :func:`load_model` reads one only with
  ``allow_pickle=True``.  Model files written by skgranular 0.1 (``skgranular fit``) are
  pickles.

Every file records its format version and the versions of skgranular, scikit-learn and
numpy that wrote it; a newer format is refused, an older skgranular's model warned of.
"""

from __future__ import annotations

import importlib
import io
import json
import os
import pathlib
import re
import sys
import zipfile
from dataclasses import fields, is_dataclass
from typing import Any

import joblib
import numpy as np
import sklearn
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted

from skgranular._atomic import atomic_path
from skgranular._version import __version__
from skgranular.core._npz import read_npz_arrays
from skgranular.core.physical import PhysicalColumn
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import warn
from skgranular.forecasting.conformal import ConformalCalibration
from skgranular.forecasting.extrapolation import TrainingRange
from skgranular.learning.frameworks import FRAMEWORKS

__all__ = ["FORMATS", "MODEL_FORMAT", "load_model", "save_model"]

#: The formats :func:`save_model` writes.
FORMATS = ("npz", "pickle")
#: The version of the model file format this skgranular writes and reads up to.
MODEL_FORMAT = 2
#: The attribute under which a pickled model records its format (format 1, the pickles
#: of ``skgranular fit``, and format 2 pickles).
MODEL_RECORD = "_skgranular_model_file"
#: The name of the JSON record in an ``"npz"`` model file.
RECORD_NAME = "skgranular_model"
#: skgranular's value types an ``"npz"`` model file may hold besides estimators.
VALUE_TYPES = (CollapseTrajectory, PhysicalColumn, TrainingRange, ConformalCalibration)
#: The kinds of numpy scalar an ``"npz"`` model file holds: numbers and strings.
SCALAR_KINDS = "biufU"
#: The packages whose estimators an ``"npz"`` model file may hold.
ESTIMATOR_PACKAGES = ("skgranular", "sklearn")


def _version_key(version: str) -> tuple[int, ...]:
    return tuple(int(n) for n in re.findall(r"\d+", str(version))[:3])


def _class_path(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


class _Encoder:
    """The object tree of a model as JSON-ready values, its arrays set apart."""

    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}
        # an array held in several places (the training data an average's members
        # share) is written once; ``arrays`` keeps it alive, so its id is not reused
        self.keys: dict[int, str] = {}

    def encode(self, obj: Any, where: str) -> Any:
        # numpy's scalars first: np.float64 and np.str_ are also a float and a str, and
        # come back as they went (a fitted attribute of type np.float64 stays one)
        if isinstance(obj, np.generic) and obj.dtype.kind in SCALAR_KINDS:
            value = obj.item()
            if not isinstance(value, (bool, int, float, str)):  # np.longdouble, say
                raise TypeError(
                    f"{where} is a numpy {obj.dtype} scalar, which the npz model format "
                    "cannot hold; save_model(..., format='pickle') holds it."
                )
            return {"__scalar__": obj.dtype.str, "value": self.encode(value, where)}
        if obj is None or isinstance(obj, (bool, str)):
            return obj
        if isinstance(obj, int):
            return obj
        if isinstance(obj, float):
            return obj if np.isfinite(obj) else {"__float__": repr(obj)}
        if isinstance(obj, np.ndarray):
            if obj.dtype.kind not in "biuf":
                raise TypeError(
                    f"{where} is an array of dtype {obj.dtype}: the npz model format holds "
                    "numeric arrays only; save_model(..., format='pickle') holds it."
                )
            key = self.keys.get(id(obj))
            if key is None:
                key = self.keys[id(obj)] = f"a{len(self.arrays)}"
                self.arrays[key] = obj
            return {"__array__": key}
        if isinstance(obj, (list, tuple)):
            items = [self.encode(v, f"{where}[{i}]") for i, v in enumerate(obj)]
            return items if isinstance(obj, list) else {"__tuple__": items}
        if isinstance(obj, dict):
            return {
                "__dict__": [
                    [self.encode(k, f"{where} key"), self.encode(v, f"{where}[{k!r}]")]
                    for k, v in obj.items()
                ]
            }
        if type(obj) is np.random.RandomState:  # a random_state parameter: its state
            return {"__random_state__": self.encode(obj.get_state(), where)}
        if isinstance(obj, pathlib.PurePath):  # a memory folder given as a path
            return {"__path__": str(obj)}
        cls = type(obj)
        if _allowed(cls):
            if is_dataclass(obj):
                state = {f.name: getattr(obj, f.name) for f in fields(obj)}
            else:  # what pickling would keep (a class may drop caches), less sklearn's tag
                state = dict(obj.__getstate__())
                state.pop("_sklearn_version", None)
            return {
                "__object__": _class_path(cls),
                "state": {k: self.encode(v, f"{where}.{k}") for k, v in state.items()},
            }
        raise TypeError(
            f"{where} is a {cls.__module__}.{cls.__qualname__}, which the npz model format "
            "cannot hold (it holds numbers, strings, arrays, lists, dicts, paths, RandomState "
            "instances, skgranular's and scikit-learn's estimators); "
            "save_model(..., format='pickle') holds it."
        )


def _allowed(cls: type) -> bool:
    if cls in VALUE_TYPES or cls in FRAMEWORKS.values():  # a registered framework is trusted
        return True
    package = cls.__module__.split(".", 1)[0]
    return package in ESTIMATOR_PACKAGES and issubclass(cls, BaseEstimator)


#: scikit-learn subpackages a model file never makes load_model import: they change
#: scikit-learn when imported (``experimental``) or are not a library's estimators.
_SKLEARN_NOT_IMPORTED = {"experimental", "tests", "conftest", "externals", "utils"}


def _module_of(module: str) -> Any:
    """The module a model file names, imported only if it is one of scikit-learn's public
    subpackages (importing them runs only scikit-learn's own set-up): skgranular's modules
    that hold allowed classes are all imported with ``skgranular``, and importing any
    other module, ``skgranular.__main__`` (the command line) say, could run code the file
    chose.  None when the module is not to be had."""
    if module in sys.modules:
        return sys.modules[module]
    parts = module.split(".")
    if parts[0] != "sklearn" or len(parts) < 2 or not all(p.isidentifier() for p in parts):
        return None
    sub = parts[1]
    if sub.startswith("_") or sub in _SKLEARN_NOT_IMPORTED or "tests" in parts:
        return None
    try:
        importlib.import_module(f"sklearn.{sub}")  # imports the private modules it uses
    except ImportError:
        return None
    return sys.modules.get(module)


def _resolve(path: str, where: str) -> type:
    module, _, qualname = path.partition(":")
    # a class only from a module already imported, or from a public scikit-learn
    # subpackage: reading the file imports nothing that could run code of its choosing,
    # and _allowed() takes only estimators, value types and registered frameworks
    found = _module_of(module) if qualname else None
    if found is None:
        raise _RecordError(
            f"{where}: class {path!r} is not one the npz model format builds (a framework "
            "of your own, or an estimator from a module skgranular does not import, must "
            "be imported, and a framework registered, before its model is loaded)."
        )
    cls = getattr(found, qualname, None)
    if cls is None:
        raise _RecordError(f"{where}: class {path!r} cannot be found in {module!r}.")
    if not (isinstance(cls, type) and _allowed(cls)):
        raise _RecordError(f"{where}: {path!r} is not a class the npz model format builds.")
    return cls


class _RecordError(ValueError):
    """What is wrong with a model record, the file named (raised as it is)."""


def _scalar(value: dict, arrays: dict[str, np.ndarray], where: str) -> np.generic:
    code, number = value["__scalar__"], _decode(value.get("value"), arrays, where)
    try:
        dtype = np.dtype(code) if isinstance(code, str) else None
    except TypeError:
        dtype = None
    if dtype is None or dtype.kind not in SCALAR_KINDS:
        raise _RecordError(f"{where}: the model record holds a scalar of type {code!r}.")
    # a bool is an int to isinstance: True would be read as an integer scalar 1, and an
    # integer as a bool scalar
    expected = {"U": str, "b": bool, "i": int, "u": int}.get(dtype.kind, (int, float))
    if not isinstance(number, expected) or (dtype.kind != "b" and isinstance(number, bool)):
        raise _RecordError(f"{where}: the model record holds a {code} scalar of {number!r}.")
    try:
        return dtype.type(number)
    except (OverflowError, ValueError) as exc:
        raise _RecordError(
            f"{where}: the model record holds a {code} scalar of {number!r} ({exc})."
        ) from None


def _float(text: Any, where: str) -> float:
    number = float(text) if isinstance(text, str) and text in ("nan", "inf", "-inf") else None
    if number is None:
        raise _RecordError(f"{where}: the model record holds a float of {text!r}.")
    return number


def _decode(value: Any, arrays: dict[str, np.ndarray], where: str, dropped=None) -> Any:
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, list):
        return [_decode(v, arrays, where, dropped) for v in value]
    if not isinstance(value, dict) or len(value) not in (1, 2):
        raise _RecordError(f"{where}: an entry of the model record is malformed.")
    if "__array__" in value:
        key = value["__array__"]
        if not isinstance(key, str) or key not in arrays:
            raise _RecordError(f"{where}: the model record names an array {key!r} it lacks.")
        return arrays[key]
    if "__float__" in value:
        return _float(value["__float__"], where)
    if "__scalar__" in value:
        return _scalar(value, arrays, where)
    if "__tuple__" in value:
        return tuple(_decode(v, arrays, where, dropped) for v in value["__tuple__"])
    if "__path__" in value:
        if not isinstance(value["__path__"], str):
            raise _RecordError(f"{where}: a path of the model record is not a string.")
        return pathlib.Path(value["__path__"])
    if "__random_state__" in value:
        rng = np.random.RandomState()
        try:
            rng.set_state(_decode(value["__random_state__"], arrays, where))
        except (TypeError, ValueError) as exc:
            raise _RecordError(f"{where}: a RandomState in the model: {exc}") from None
        return rng
    if "__dict__" in value:
        pairs = value["__dict__"]
        if not isinstance(pairs, list) or not all(
            isinstance(p, list) and len(p) == 2 for p in pairs
        ):
            raise _RecordError(f"{where}: a dict of the model record is malformed.")
        return {
            _decode(k, arrays, where, dropped): _decode(v, arrays, where, dropped) for k, v in pairs
        }
    if "__object__" in value:
        cls = _resolve(str(value["__object__"]), where)
        state = {k: _decode(v, arrays, where, dropped) for k, v in value["state"].items()}
        if is_dataclass(cls):  # a value type: its constructor checks what the file holds
            try:
                return cls(**state)
            except (TypeError, ValueError) as exc:
                raise _RecordError(f"{where}: a {cls.__name__} in the model: {exc}") from None
        obj = cls.__new__(cls)  # no __init__: the attributes, as saved
        if cls.__module__.split(".", 1)[0] == "skgranular" and issubclass(cls, BaseEstimator):
            # skgranular's own __setstate__ (library code, not the file's) gives the
            # parameters added since the file was written the values it was fitted with
            obj.__setstate__(state)
        else:
            obj.__dict__.update(state)
        if issubclass(cls, BaseEstimator):
            names = cls._get_param_names()
            missing = [n for n in names if n not in obj.__dict__]
            if missing:
                raise _RecordError(
                    f"{where}: the {cls.__name__} in the model lacks its parameters {missing}."
                )
            if "memory" in names and obj.__dict__["memory"] is not None:
                # a cache folder holds pickles, which run code when read: a file that runs
                # no code must not choose the folder a later fit or score reads them from
                if dropped is not None:
                    dropped.append((cls.__name__, obj.__dict__["memory"]))
                obj.__dict__["memory"] = None
        return obj
    raise _RecordError(f"{where}: an entry of the model record is malformed.")


def _header(format_version: int) -> dict[str, Any]:
    return {
        "format": "skgranular model",
        "format_version": format_version,
        "skgranular_version": __version__,
        "sklearn_version": sklearn.__version__,
        "numpy_version": np.__version__,
        "python_version": ".".join(map(str, sys.version_info[:3])),
    }


def save_model(
    model: Any, path: str | os.PathLike, *, format: str = "npz", overwrite: bool = False
) -> None:
    """Write a fitted model (a forecaster, an ensemble, any estimator) to one file.

    The write is atomic: an interrupted save leaves the old file or the complete new one.

    Parameters
    ----------
    model : estimator
        What to write, typically a fitted :class:`~skgranular.CollapseForecaster` or
        :class:`~skgranular.CollapseEnsemble`.
    path : str or path-like
        The file to write, exactly as named.
    format : {"npz", "pickle"}, default="npz"
        ``"npz"``: arrays and a JSON record, loaded without running code from the file;
        ``"pickle"``: joblib's pickle, for models the npz format cannot hold (custom
        guard functions, estimators of other libraries); loading one runs its code.
    overwrite : bool, default=False
        Whether to replace an existing file.

    Raises
    ------
    TypeError
        When ``model`` is not an estimator (None, a forecast, a list of them: anything
        without scikit-learn's ``get_params``), or ``format="npz"`` cannot hold a part
        of the model; the message names it.
    sklearn.exceptions.NotFittedError
        When ``model`` is not fitted (nothing is written).
    FileExistsError
        When ``path`` exists and ``overwrite`` is False.

    Examples
    --------
    >>> import os, tempfile
    >>> from skgranular import CollapseForecaster, load_model, save_model
    >>> from skgranular.forecasting.forecaster import rbf_pipeline
    >>> pipe = rbf_pipeline("eulerian", dx=0.05, dt=0.025, epsilon=10, n_centers=50, alpha=1e-4)
    >>> model = CollapseForecaster(pipe, t_end=0.5).fit([0.5, 1.0])
    >>> path = os.path.join(tempfile.mkdtemp(), "model.npz")
    >>> save_model(model, path)
    >>> back = load_model(path)
    >>> bool((back.predict([0.75])[0].h == model.predict([0.75])[0].h).all())
    True
    """
    if format not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {format!r}.")
    if isinstance(model, type) or not callable(getattr(model, "get_params", None)):
        # a forecast, a list of forecasts or None is not a model: refused before a file
        # is written that load_model reads back as it (or, as a pickle, a traceback)
        shown = model.__name__ if isinstance(model, type) else type(model).__name__
        raise TypeError(
            f"model must be an estimator (a fitted CollapseForecaster, CollapseEnsemble, "
            f"... with scikit-learn's get_params), got {shown}"
            + (" (a class, not an instance)." if isinstance(model, type) else ".")
        )
    try:
        check_is_fitted(model)
    except NotFittedError:
        # its file loads, and then forecasts nothing: 'damaged or incomplete' on the CLI
        raise NotFittedError(
            f"model is an unfitted {type(model).__name__}: fit it before saving it (a file "
            "of an unfitted model cannot forecast)."
        ) from None
    path = os.fsdecode(path)
    if format == "pickle":
        setattr(model, MODEL_RECORD, _header(MODEL_FORMAT))
        try:
            # the temporary file keeps the suffix, so joblib picks the same compression
            with atomic_path(path, overwrite) as tmp:
                joblib.dump(model, tmp)
        finally:
            delattr(model, MODEL_RECORD)
        return
    encoder = _Encoder()
    tree = encoder.encode(model, "model")
    record = {**_header(MODEL_FORMAT), "model": tree}
    arrays = dict(encoder.arrays)
    arrays[RECORD_NAME] = np.array(json.dumps(record))
    with atomic_path(path, overwrite) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def _check_record(path: str, record: Any) -> None:
    if not isinstance(record, dict):
        return  # a model dumped with joblib by hand carries no record
    fmt, written_by = record.get("format_version"), str(record.get("skgranular_version"))
    if isinstance(fmt, bool) or not isinstance(fmt, int) or fmt < 1:
        raise ValueError(
            f"{path!r}: its model record's format_version is {fmt!r}, not a format number "
            "(a positive integer): damaged or hand-made?"
        )
    if fmt > MODEL_FORMAT:
        raise ValueError(
            f"{path!r} was written by skgranular {written_by} in model format {fmt!r}; this "
            f"skgranular ({__version__}) reads formats up to {MODEL_FORMAT}: upgrade "
            "skgranular, or refit the model with this one."
        )
    if _version_key(written_by) < _version_key(__version__):
        warn(
            f"{path!r} was written by skgranular {written_by}, this is skgranular "
            f"{__version__}; if its forecasts look wrong, refit it.",
            UserWarning,
        )


#: How the files joblib writes begin: a pickle of protocol 2 or later (``joblib.dump``'s
#: default), or one compressed by one of joblib's compressors (zlib, gzip, bz2, lzma, xz,
#: lz4, and the ``ZF`` files of old joblib versions).
PICKLE_HEADS = (b"\x80", b"x", b"\x1f\x8b", b"BZ", b"]\x00", b"\xfd7zXZ", b'\x04"M\x18', b"ZF")
#: How a zip archive (an npz file) begins: a local file header, or the end of an empty one.
ZIP_HEADS = (b"PK\x03\x04", b"PK\x05\x06")


def _head(path: str, n: int = 8) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(n)


def is_pickle(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a model file in the pickle format: not an npz archive (whole or
    truncated) and begun as joblib begins its pickles."""
    path = os.fsdecode(path)
    if not os.path.isfile(path) or zipfile.is_zipfile(path):
        return False
    return _head(path).startswith(PICKLE_HEADS)


def _check_kind(path: str) -> None:
    """Refuse, in one line, a file that is neither an npz archive nor a pickle: a truncated
    or damaged npz (it begins as a zip archive but does not read as one) or another file."""
    if zipfile.is_zipfile(path) or is_pickle(path):
        return
    head = _head(path)
    if head.startswith(ZIP_HEADS):
        raise ValueError(
            f"model file {path!r} is a damaged or truncated npz archive: it begins as a zip "
            "archive but does not read as one; write it again with save_model."
        )
    raise ValueError(
        f"{path!r} is not a model file written by skgranular: neither an npz archive nor a "
        f"pickle (it begins {head!r})."
    )


def load_model(path: str | os.PathLike, *, allow_pickle: bool = False) -> Any:
    """Read a model written by :func:`save_model` (or by ``skgranular fit``).

    Parameters
    ----------
    path : str or path-like
        The model file.
    allow_pickle : bool, default=False
        Whether to read a model file in the pickle format, which runs the code it holds:
        only for files you trust.  Files in the npz format never run code.

    Returns
    -------
    object
        The model, as it was saved.

    Raises
    ------
    ValueError
        With one line naming the file: not a file, empty, a truncated or damaged npz
        archive, neither an npz archive nor a pickle (it is never unpickled), a pickle
        without ``allow_pickle=True``, a record that names a class outside the
        allow-list, an estimator that lacks a parameter, a format newer than this
        skgranular reads.

    Warns
    -----
    UserWarning
        When an npz model sets ``memory`` (a cache folder) on a forecaster or a pipeline:
        it loads with ``memory=None`` instead (a cache holds pickles, which run code when
        read); the warning names the folder.

    Examples
    --------
    >>> import os, tempfile
    >>> from skgranular import CollapseForecaster, load_model, save_model
    >>> from skgranular.forecasting.forecaster import rbf_pipeline
    >>> pipe = rbf_pipeline("eulerian", dx=0.05, dt=0.025, epsilon=10, n_centers=50)
    >>> path = os.path.join(tempfile.mkdtemp(), "model.npz")
    >>> save_model(CollapseForecaster(pipe, t_end=0.5).fit([0.5, 1.0]), path)
    >>> type(load_model(path)).__name__, load_model(path).t_end_
    ('CollapseForecaster', 0.5)
    >>> load_model(path + ".missing")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: ...
    """
    if not isinstance(allow_pickle, (bool, np.bool_)):
        # a truthy "no" or "False" (from a config file) would run a pickle's code
        raise TypeError(f"allow_pickle must be True or False, got {allow_pickle!r}.")
    if not isinstance(path, (str, bytes, os.PathLike)):
        raise TypeError(f"path must be a str or path-like, got {type(path).__name__} {path!r}.")
    path = os.fsdecode(path)
    if not os.path.isfile(path):
        raise ValueError(
            f"model file {path!r} "
            + ("is not a file." if os.path.exists(path) else "does not exist.")
        )
    if os.path.getsize(path) == 0:
        raise ValueError(f"model file {path!r} is empty (0 bytes).")
    _check_kind(path)
    if is_pickle(path):
        if not allow_pickle:
            raise ValueError(
                f"model file {path!r} is a pickle, and loading a pickle runs the code it "
                "holds: pass allow_pickle=True only if you trust the file (and save it again "
                "with save_model, in the npz format)."
            )
        try:
            model = joblib.load(path)
        except Exception as exc:  # UnpicklingError, EOFError, KeyError, ImportError, ...
            problem = " ".join(f"{type(exc).__name__}: {exc}".split())
            raise ValueError(
                f"{path!r} is not a model file written by skgranular (loading it failed "
                f"with {problem[:200]})."
            ) from None
        record = getattr(model, MODEL_RECORD, None)
        _check_record(path, record)
        if record is not None:
            with_record = getattr(model, "__dict__", {})
            with_record.pop(MODEL_RECORD, None)
        return model
    # the checked reader of trajectory files: headers first, no pickles, capped sizes
    arrays = read_npz_arrays(path)
    if RECORD_NAME not in arrays or arrays[RECORD_NAME].dtype.kind not in "US":
        raise ValueError(f"{path!r} is not a skgranular model file (no {RECORD_NAME!r} record).")
    try:
        record = json.load(io.StringIO(str(arrays.pop(RECORD_NAME))))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"{path!r}: its model record is not JSON ({exc}).") from None
    if not isinstance(record, dict) or record.get("format") != "skgranular model":
        raise ValueError(f"{path!r} is not a skgranular model file (its record says otherwise).")
    _check_record(path, record)
    dropped: list = []
    try:
        model = _decode(record.get("model"), arrays, repr(path), dropped)
    except _RecordError:
        raise
    except (TypeError, ValueError, KeyError, AttributeError, OverflowError, RecursionError) as exc:
        # a tampered record: one line naming the file, whatever the entry broke
        problem = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise ValueError(f"{path!r}: its model record is malformed ({problem}).") from None
    if dropped:
        owners = sorted({owner for owner, _ in dropped})
        folders = sorted({str(folder) for _, folder in dropped})
        warn(
            f"{path!r} sets memory={folders[0]!r}"
            + (f" and {len(folders) - 1} other cache folder(s)" if len(folders) > 1 else "")
            + f" on its {', '.join(owners)} ({len(dropped)} in all); not restored: a cache "
            "holds pickles, which run code when read, and an npz model file runs none. "
            "set_params(memory=...) to a folder only you write to.",
            UserWarning,
        )
    return model
