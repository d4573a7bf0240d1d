"""Reading skgranular's .npz files safely (private): checks before any array is read.

Headers are read first, so pickled, non-numeric or oversized arrays are refused
before anything is allocated; values are checked for NaN, inf and magnitudes
beyond :data:`MAX_ABS_VALUE`; the metadata's format is checked.  Used by
:meth:`skgranular.CollapseTrajectory.load` and :func:`skgranular.io.load_profiles`.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from collections.abc import Callable

import numpy as np

from skgranular._version import __version__
from skgranular.core.physical import physical_column_of
from skgranular.core.scaling import aspect_ratio_from_width

__all__ = [
    "ARRAY_NAMES",
    "MAX_ABS_VALUE",
    "MAX_ARRAY_VALUES",
    "MAX_FILE_VALUES",
    "MAX_GRID_VALUES",
    "TRAJECTORY_FORMAT",
    "check_material_shapes",
    "check_parts",
    "check_values",
    "read_meta",
    "read_npz_arrays",
]

#: The trajectory file format :meth:`CollapseTrajectory.save` writes (the ``version``
#: of its metadata); :meth:`CollapseTrajectory.load` reads this format and older ones.
TRAJECTORY_FORMAT = 1

#: Largest number of values in one array stored in an .npz file that a reader
#: allocates (160 MB of float64), checked from the array's header before reading it.
MAX_ARRAY_VALUES = 20_000_000

#: Largest number of values, all arrays together, that a reader takes from one file.
MAX_FILE_VALUES = 50_000_000

#: Largest grid ``n_times x n_cells`` that :func:`skgranular.io.load_profiles` lays
#: profiles out on, computed from the spacings before anything is allocated: the
#: reader's peak memory is about 48 bytes per value (measured: a grid of 2e7 values
#: took 1.1 GB), so about 240 MB at the limit.
MAX_GRID_VALUES = 5_000_000

#: Largest magnitude of a value the readers accept.  No profile needs more in either
#: scaled or SI units, and larger ones (``1e308``) overflow later in the scaling,
#: mass integrals or interpolation.
MAX_ABS_VALUE = 1e12

MAX_META_CHARS = 10_000_000
NPY_HEADERS = {
    (1, 0): np.lib.format.read_array_header_1_0,
    (2, 0): np.lib.format.read_array_header_2_0,
}


def check_values(
    path: str, name: str, values: np.ndarray, locate: Callable[[int], str] | None = None
) -> None:
    """Refuse non-finite values and values beyond :data:`MAX_ABS_VALUE` in an array
    read from ``path``, naming the first one (``locate`` turns its flat index into
    words, e.g. a CSV line; by default the array index)."""
    if np.asarray(values).dtype.kind not in "biuf":
        raise ValueError(
            f"{path!r}: {name} holds {np.asarray(values).dtype} values, not real numbers."
        )
    values = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(values) <= MAX_ABS_VALUE)
    if not bad.any():
        return
    flat = int(np.flatnonzero(bad.ravel())[0])
    value = float(values.ravel()[flat])
    if locate is not None:
        where = locate(flat)
    else:
        index = np.unravel_index(flat, values.shape) if values.ndim else ()
        where = f"{name}[{', '.join(str(int(i)) for i in index)}]" if index else name
    count = int(bad.sum())
    more = f" (and {count - 1} more)" if count > 1 else ""
    if math.isfinite(value):
        raise ValueError(
            f"{path!r}: {where} is {value!r}{more}, beyond the limit |{name}| <= "
            f"{MAX_ABS_VALUE:g} of values skgranular reads (larger ones overflow later)."
        )
    raise ValueError(f"{path!r}: {where} is {value!r}{more}; values must be finite.")


def read_npz_arrays(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read every array of an .npz file, checked before anything is allocated.

    Plain numeric arrays only (no pickles: nothing in the file runs), each of at most
    :data:`MAX_ARRAY_VALUES` values and :data:`MAX_FILE_VALUES` in all, and a string
    array only under the name ``meta``.  Every problem (not a file, empty, not a zip
    archive, truncated or damaged, a pickled or oversized array) is a one-line
    ``ValueError`` naming the file.
    """
    path = os.fsdecode(path)
    if not os.path.exists(path):
        raise ValueError(f"path {path!r} does not exist.")
    if not os.path.isfile(path):
        raise ValueError(f"path {path!r} is not a file.")
    with open(path, "rb") as fh:
        head = fh.read(6)
    if not head:
        raise ValueError(f"{path!r} is empty (0 bytes); an .npz file is a zip archive of arrays.")
    if head == b"\x93NUMPY":
        raise ValueError(
            f"{path!r} holds a single .npy array, not an .npz archive of named arrays "
            "(write it with numpy.savez)."
        )
    if not zipfile.is_zipfile(path):
        raise ValueError(
            f"{path!r} is not an .npz file: it is not a zip archive (truncated, or another "
            "format renamed?)."
        )
    arrays: dict[str, np.ndarray] = {}
    total = 0
    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                if not info.filename.endswith(".npy"):
                    raise ValueError(f"it holds {info.filename!r}, which is not a .npy array")
                key = info.filename[:-4]
                if key in arrays:
                    raise ValueError(f"it holds the array {key!r} twice")
                with zf.open(info) as member:
                    version = np.lib.format.read_magic(member)
                    if version not in NPY_HEADERS:
                        raise ValueError(f"array {key!r} is in .npy format {version}, unsupported")
                    shape, _, dtype = NPY_HEADERS[version](member)
                n_values = math.prod(shape)
                if dtype.hasobject:
                    raise ValueError(
                        f"array {key!r} holds pickled Python objects; skgranular reads plain "
                        "numeric arrays only and never unpickles a data file"
                    )
                if key == "meta" and (dtype.kind not in "US" or n_values != 1):
                    raise ValueError("its 'meta' is not one string")
                if dtype.kind in "US" and dtype.itemsize * n_values > 4 * MAX_META_CHARS:
                    raise ValueError(f"its string array {key!r} is longer than the limit")
                if dtype.kind not in "biufUS":
                    raise ValueError(f"array {key!r} has dtype {dtype}, not a real number type")
                if n_values > MAX_ARRAY_VALUES:
                    raise ValueError(
                        f"array {key!r} has shape {tuple(shape)} = {n_values:.3g} values, beyond "
                        f"the limit of {MAX_ARRAY_VALUES:.3g} values per array skgranular reads"
                    )
                total += n_values
                if total > MAX_FILE_VALUES:
                    raise ValueError(
                        f"its arrays hold more than {MAX_FILE_VALUES:.3g} values together, "
                        "the limit skgranular reads from one file"
                    )
                with zf.open(info) as member:
                    arrays[key] = np.lib.format.read_array(member, allow_pickle=False)
    except ValueError as exc:
        raise ValueError(f"{path!r}: {exc}.") from None
    except Exception as exc:  # BadZipFile, zlib.error, EOFError, OSError, ...
        raise ValueError(
            f"{path!r} is damaged or truncated: reading it failed with {type(exc).__name__}: {exc}"
        ) from None
    return arrays


ARRAY_NAMES = {"t", "x", "h", "u", "material_x0", "material_x", "material_h", "material_u"}


def is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def read_meta(path: str, raw: np.ndarray) -> dict:
    """The metadata of a trajectory file, checked: format, version, the fields."""

    try:
        text = raw.reshape(-1)[0].item()
        meta = json.loads(text.decode("utf-8") if isinstance(text, bytes) else text)
    except ValueError as exc:  # also UnicodeDecodeError
        raise ValueError(f"{path!r}: its metadata is not valid JSON ({exc}).") from None
    except RecursionError:
        raise ValueError(
            f"{path!r}: its metadata is JSON nested too deeply to read (damaged or hand-made?)."
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != "skgranular.CollapseTrajectory":
        raise ValueError(
            f"{path!r} is not a skgranular trajectory file: its metadata does not say "
            "format 'skgranular.CollapseTrajectory'."
        )
    version = meta.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise ValueError(f"{path!r}: its trajectory format version {version!r} is not valid.")
    if version > TRAJECTORY_FORMAT:
        writer = meta.get("skgranular_version", "a newer skgranular")
        raise ValueError(
            f"{path!r} was written by skgranular {writer} in trajectory format {version}; "
            f"this skgranular ({__version__}) reads formats up to {TRAJECTORY_FORMAT}: "
            "upgrade skgranular to read it."
        )
    missing = [k for k in ("column_width", "aspect_ratio", "t_rest", "settings") if k not in meta]
    if missing:
        raise ValueError(f"{path!r}: its metadata lacks {missing} (damaged or hand-made?).")
    for key in ("column_width", "aspect_ratio", "t_rest"):
        value = meta[key]
        if key == "column_width" or value is not None:
            if not (is_number(value) and math.isfinite(value) and abs(value) <= MAX_ABS_VALUE):
                raise ValueError(
                    f"{path!r}: its metadata gives {key}={value!r}, not a finite number."
                )
    if meta["aspect_ratio"] is not None and meta["aspect_ratio"] <= 0:
        raise ValueError(f"{path!r}: aspect_ratio must be positive, got {meta['aspect_ratio']!r}.")
    if not isinstance(meta["settings"], dict):
        raise ValueError(f"{path!r}: its metadata's settings are not a mapping.")
    return meta


def check_material_shapes(path: str, arrays: dict[str, np.ndarray]) -> None:
    n_times = arrays["t"].size if arrays["t"].ndim == 1 else None
    paths = [n for n in ("material_x", "material_h", "material_u") if n in arrays]
    if not paths and "material_x0" not in arrays:
        return
    if "material_x0" not in arrays or arrays["material_x0"].ndim != 1:
        raise ValueError(
            f"{path!r}: material point paths need material_x0, one position per point."
        )
    expected = (n_times, arrays["material_x0"].size)
    for name in paths:
        if arrays[name].shape != expected:
            raise ValueError(
                f"{path!r}: {name} must have shape (len(t), len(material_x0)) = {expected}, "
                f"got {arrays[name].shape}."
            )


#: Relative slack of the checks that a trajectory file's parts agree: files hold every
#: number to full precision, so what they disagree by beyond round-off is a contradiction.
PARTS_TOLERANCE = 1e-9


def recorded_angles(settings: dict) -> tuple[float, float] | None:
    """The friction angles a trajectory's settings say it was scaled with: those of its
    DEM scaling record (``settings["scaling"]``), else the solver's own settings; None
    when it records neither pair."""
    for record in (settings.get("scaling"), settings):
        if isinstance(record, dict):
            pair = (record.get("internal_friction_angle"), record.get("basal_friction_angle"))
            if all(is_number(a) for a in pair):
                return float(pair[0]), float(pair[1])
    return None


def expected_aspect_ratio(traj) -> tuple[float, str] | None:
    """The aspect ratio a trajectory's other parts imply, and where it comes from: its
    physical column's ``height / width``, else its width at the friction angles it
    records (not for a trajectory in the units of a similarity factor, whose width is
    the column's in other units); None when nothing says."""
    column = physical_column_of(traj)
    if column is not None:
        return column.aspect_ratio, f"of the physical column it records ({column})"
    if "similarity_factor" in traj.settings:
        return None
    angles = recorded_angles(traj.settings)
    if angles is None:
        return None
    try:
        expected = aspect_ratio_from_width(traj.column_width, *angles)
    except (TypeError, ValueError):
        return None  # angles the scaling refuses: nothing to compare with
    return expected, (
        f"of column_width={traj.column_width!r} at the friction angles it records "
        f"(internal {angles[0]!r}, basal {angles[1]!r} degrees)"
    )


def check_parts(path: str, traj) -> None:
    """Refuse a trajectory read from ``path`` whose parts contradict each other: a grid
    that does not start half a cell from the wall, a column wider than the domain,
    material points outside the domain, or an aspect ratio its width (at the angles it
    records) or its physical column contradicts.  One line naming the file, the field
    and the values."""
    dx = float(traj.x[1] - traj.x[0])
    x0 = float(traj.x[0])
    if not abs(x0 - 0.5 * dx) <= 1e-6 * dx:
        raise ValueError(
            f"{path!r}: its grid does not start at the wall: x[0]={x0!r}, not dx/2="
            f"{0.5 * dx!r} (cells of width dx={dx!r} from the wall x = 0)."
        )
    domain = float(traj.x[-1]) + 0.5 * dx
    if traj.column_width > domain * (1.0 + PARTS_TOLERANCE):
        raise ValueError(
            f"{path!r}: column_width={traj.column_width!r} is wider than its domain, which "
            f"ends at x={domain!r} (x[-1] + dx/2)."
        )
    slack = PARTS_TOLERANCE * domain
    for name in ("material_x0", "material_x"):
        values = getattr(traj, name)
        if values is None:
            continue
        outside = (values < -slack) | (values > domain + slack)
        if outside.any():
            flat = int(np.flatnonzero(outside.ravel())[0])
            index = ", ".join(str(int(i)) for i in np.unravel_index(flat, values.shape))
            count = int(outside.sum())
            more = f" (and {count - 1} more)" if count > 1 else ""
            raise ValueError(
                f"{path!r}: {name}[{index}]={float(values.ravel()[flat])!r}{more} lies outside "
                f"its domain [0, {domain!r}]: material points lie between the wall and the "
                "domain's end."
            )
    expected = expected_aspect_ratio(traj) if traj.aspect_ratio is not None else None
    if expected is not None:
        value, source = expected
        if not math.isclose(traj.aspect_ratio, value, rel_tol=PARTS_TOLERANCE):
            raise ValueError(
                f"{path!r}: aspect_ratio={traj.aspect_ratio!r} contradicts the aspect ratio "
                f"{value!r} {source}."
            )
