"""Reading profile files (private): CSV parsing and the checks of what was read.

Every function reports what is wrong with a file in one line that names it; the
interface is :func:`skgranular.io.load_profiles`.
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter

import numpy as np

from skgranular.core._npz import MAX_ABS_VALUE, MAX_GRID_VALUES, check_values, read_npz_arrays
from skgranular.core.physical import PhysicalColumn
from skgranular.core.scaling import DEFAULT_BASAL_FRICTION_ANGLE, DEFAULT_INTERNAL_FRICTION_ANGLE
from skgranular.core.trajectory import CollapseTrajectory

#: Second line of every CSV written by :func:`save_profiles`.
CSV_MARKER = "# written by skgranular"
TRAILER = re.compile(r"# end: (\d+) rows")
#: What the second line of a CSV in physical units says (``units="physical"``); the
#: line then records the column as ``column {...}`` (JSON of ``PhysicalColumn.to_dict``).
PHYSICAL_UNITS = "t in s, x in m, h in m, u in m/s"
RECORDED_COLUMN = re.compile(r"; column (\{[^{}]*\})")
#: What the second line of a CSV in the model's units says (``units="scaled"``, from
#: skgranular 0.1.0 on); the line then records the trajectory's column as
#: ``scaled column {"column_width": ..., "aspect_ratio": ...}``.
SCALED_UNITS = "t, x, h, u in the model's scaled units"
SCALED_COLUMN = re.compile(r"; scaled column (\{[^{}]*\})")
#: Both kinds of CSV record the trajectory's grid, ``grid {"dx": ..., "n_cells": ...}``
#: (``dx`` in the model's units): the samples are the centres of its cells.
RECORDED_GRID = re.compile(r"; grid (\{[^{}]*\})")
#: CSVs written by skgranular record the time of rest in the file's units of time,
#: ``rest {"t_rest": ...}`` (null for a run that never came to rest).
RECORDED_REST = re.compile(r"; rest (\{[^{}]*\})")


def read_text(path: str) -> str:
    with open(path, "rb") as fh:
        raw = fh.read()
    try:
        return raw.decode("utf-8-sig")  # a byte order mark is no error
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ValueError(
            f"{path!r} is not UTF-8 text: byte {raw[exc.start]:#04x} on line {line} (offset "
            f"{exc.start}); a CSV of profiles is UTF-8 (a binary file, or another encoding?)."
        ) from None


def parse_failure(path, rows, line_no, names, usecols, exc) -> ValueError:
    """The first field of ``rows`` that is not a number, with its line and column."""
    for row, number in zip(rows, line_no, strict=True):
        fields = row.split(",")
        for c in usecols:
            try:
                # Python's float takes digits grouped with '_' ("1_000"), numpy's not
                if "_" in fields[c]:
                    raise ValueError(fields[c])
                float(fields[c])
            except ValueError:
                return ValueError(
                    f"{path!r}: line {number}, column {names[c]}: {fields[c].strip()!r} is not "
                    "a number."
                )
    return ValueError(f"{path!r}: not a numeric CSV file: {exc}")


def read_csv(path):
    text = read_text(path)
    if not text.strip():
        raise ValueError(
            f"{path!r} is empty; a CSV of profiles starts with a header line naming the "
            "columns t, x and h (and optionally u)."
        )
    # CRLF and old Mac CR-only line ends are line ends too
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    header = lines[0].strip()
    names = [n.strip().strip("\"'").lower() for n in header.split(",")]
    for required in ("t", "x", "h"):
        if required not in names:
            other = next((sep for sep in (";", "\t", "|") if sep in header), None)
            hint = (
                ""
                if other is None or "," in header
                else f" (its fields are separated by {other!r}: skgranular reads "
                "comma-separated values, with '.' as the decimal point)"
            )
            raise ValueError(
                f"{path!r}: the CSV header must name columns t, x and h "
                f"(and optionally u), got {header!r}{hint}."
            )
    counts = Counter(names)  # names.count in a loop is quadratic in a huge header
    twice = sorted(n for n, c in counts.items() if n and c > 1)
    if twice:
        raise ValueError(
            f"{path!r}: the header names the column(s) {', '.join(twice)} more than once "
            f"({header!r}); each column must appear once."
        )
    rows, line_no = [], []
    for number, line in enumerate(lines[1:], start=2):
        content = line.split("#", 1)[0].strip()
        if content:
            rows.append(content)
            line_no.append(number)
    if len(lines) > 1 and lines[1].startswith(CSV_MARKER):
        last = next((ln.strip() for ln in reversed(lines) if ln.strip()), "")
        match = TRAILER.fullmatch(last)
        if match is None:
            shown = last if len(last) <= 40 else last[:37] + "..."
            raise ValueError(
                f"{path!r} is incomplete (truncated?): a CSV written by skgranular "
                f"ends with a line '# end: <n> rows', this one ends with {shown!r}."
            )
        expected = int(match.group(1))
        if len(rows) != expected:
            raise ValueError(
                f"{path!r} is incomplete: its last line says {expected} rows, it holds {len(rows)}."
            )
    if not rows:
        raise ValueError(f"{path!r} holds no rows of data after its header.")
    for row, number in zip(rows, line_no, strict=True):
        if row.count(",") + 1 != len(names):
            raise ValueError(
                f"{path!r}: line {number} has {row.count(',') + 1} values, the header names "
                f"{len(names)} columns."
            )
    wanted = [n for n in ("t", "x", "h", "u") if n in names]
    usecols = [names.index(n) for n in wanted]
    try:
        data = np.loadtxt(rows, delimiter=",", usecols=usecols, ndmin=2, comments=None)
    except ValueError as exc:
        raise parse_failure(path, rows, line_no, names, usecols, exc) from None
    cols = {n: data[:, i] for i, n in enumerate(wanted)}
    for name, values in cols.items():
        check_values(path, name, values, lambda i, name=name: f"line {line_no[i]}, {name}")
    t, x = cols["t"], cols["x"]
    order = np.lexsort((x, t))
    starts = np.flatnonzero(np.diff(t[order]) != 0) + 1
    times, profiles = [], []
    for idx in np.split(order, starts):
        xs = x[idx]
        same = np.flatnonzero(np.diff(xs) == 0)
        if same.size:
            i, j = sorted(idx[same[0] : same[0] + 2])
            key = f"(t={float(t[i])!r}, x={float(x[i])!r})"
            differ = [n for n in wanted[2:] if cols[n][i] != cols[n][j]]
            if differ:
                n = differ[0]
                raise ValueError(
                    f"{path!r}: lines {line_no[i]} and {line_no[j]} give two samples at {key} "
                    f"with different values ({n}={float(cols[n][i])!r} and "
                    f"{n}={float(cols[n][j])!r}); each (t, x) must appear once."
                )
            raise ValueError(
                f"{path!r}: lines {line_no[i]} and {line_no[j]} repeat the sample at {key} "
                "(exact duplicates); each (t, x) must appear once: remove the repeated rows."
            )
        times.append(t[idx[0]])
        profiles.append((xs, cols["h"][idx], cols["u"][idx] if "u" in cols else None))
    return np.array(times), profiles


def sort_unique(path: str, name: str, values: np.ndarray, what: str) -> np.ndarray:
    """The order that sorts ``values`` (reversed or shuffled data are sortable);
    repeated values are an error naming them."""
    order = np.argsort(values, kind="stable")
    same = np.flatnonzero(np.diff(values[order]) == 0)
    if same.size:
        i, j = sorted(order[same[0] : same[0] + 2])
        raise ValueError(
            f"{path!r}: {name} holds the {what} {float(values[i])!r} twice ({name}[{i}] and "
            f"{name}[{j}]); each {what} must appear once."
        )
    return order


def records_scaled_units(path: str) -> bool:
    """Whether a file says it is in the model's units: a skgranular trajectory file (an
    ``.npz`` holding its ``meta``, as :func:`read_npz_profiles` tells them) or a CSV whose
    second line says so (:data:`SCALED_UNITS`); False for any other file, or one that
    does not read."""
    import zipfile

    try:
        if path.lower().endswith(".npz"):
            with zipfile.ZipFile(path) as archive:  # the listing alone, not the arrays
                return "meta.npy" in archive.namelist()
        if path.lower().endswith(".csv"):
            second = second_line(path)
            return second.startswith(CSV_MARKER) and SCALED_UNITS in second
    except (OSError, ValueError, zipfile.BadZipFile):
        pass
    return False


def read_npz_profiles(path):
    arrays = read_npz_arrays(path)
    if "meta" in arrays:
        return arrays
    # names in any case, as a CSV's header: a measured "U" was left out in silence (and
    # the velocity estimated from mass conservation instead)
    by_name: dict[str, str] = {}
    for name in arrays:
        key = name.lower()
        if key in ("t", "x", "h", "u"):
            if key in by_name:
                raise ValueError(
                    f"{path!r} holds both arrays {by_name[key]!r} and {name!r}; name each of "
                    "t, x, h and u once."
                )
            by_name[key] = name
    renamed = {name: key for key, name in by_name.items()}
    arrays = {renamed.get(name, name): values for name, values in arrays.items()}
    for required in ("t", "x", "h"):
        if required not in arrays:
            raise ValueError(
                f"{path!r}: an .npz file of profiles needs arrays t, x and h, "
                f"it has {sorted(arrays)}."
            )
    got = {n: arrays[n] for n in ("t", "x", "h", "u") if n in arrays}
    for name, values in got.items():
        check_values(path, name, values)
    t, x, h = (np.asarray(got[n], float) for n in ("t", "x", "h"))
    u = np.asarray(got["u"], float) if "u" in got else None
    for name, values in (("t", t), ("x", x)):
        if values.ndim != 1:
            raise ValueError(f"{path!r}: {name} must be 1-D, got shape {values.shape}.")
    if h.shape != (t.size, x.size):
        raise ValueError(
            f"{path!r}: h must have shape (len(t), len(x)) = {(t.size, x.size)}, got {h.shape}."
        )
    if u is not None and u.shape != h.shape:
        raise ValueError(f"{path!r}: u must have the shape of h {h.shape}, got {u.shape}.")
    ox = sort_unique(path, "x", x, "position")
    ot = sort_unique(path, "t", t, "time")
    x, h = x[ox], h[np.ix_(ot, ox)]
    u = None if u is None else u[np.ix_(ot, ox)]
    return t[ot], [(x, h[n], None if u is None else u[n]) for n in range(t.size)]


def trajectory_file(path, arrays, column_width, dx, h0, angles):
    """A trajectory file is read as it is: arguments that would change it are refused
    (they may repeat what the file holds)."""
    if h0 is not None:
        raise ValueError(
            f"h0={h0!r} is for dimensional profiles, and {path!r} is a skgranular trajectory "
            "file, already in the model's units: load it without h0 (--h0 on the command line)."
        )
    defaults = {
        "internal_friction_angle": DEFAULT_INTERNAL_FRICTION_ANGLE,
        "basal_friction_angle": DEFAULT_BASAL_FRICTION_ANGLE,
        "g": 9.81,
    }
    for name, value in angles.items():
        if value != defaults[name]:
            raise ValueError(
                f"{name}={value!r} is for scaling dimensional profiles, and {path!r} is a "
                f"skgranular trajectory file, already scaled: load it without {name}."
            )
    traj = CollapseTrajectory._from_arrays(path, arrays)
    for name, given, held in (
        ("dx", dx, traj.dx),
        ("column_width", column_width, traj.column_width),
    ):
        if given is not None and not math.isclose(given, held, rel_tol=1e-9):
            raise ValueError(
                f"{name}={given!r} differs from the {held:.12g} of the skgranular trajectory file "
                f"{path!r}, which is read as it is: load it without {name}."
            )
    return traj


def recorded_cells(path, times, profiles, grid: dict, *, positions: bool):
    """The profiles of a CSV written by skgranular on the cells it records, as they are:
    ``(x, H, U)`` (``U`` None where a profile has no velocities).  Every profile must
    hold one sample at the centre of every cell; ``positions`` takes the file's own
    positions as the grid (exact for a CSV in the model's units), else the recorded
    cells' centres (a CSV in metres, whose positions were scaled back)."""
    n, dx = grid["n_cells"], grid["dx"]
    centres = (np.arange(n) + 0.5) * dx
    for time, (x, _, _) in zip(times, profiles, strict=True):
        if x.size != n or not np.all(np.abs(x - centres) <= 1e-6 * dx):
            first = f"{float(x[0])!r} to {float(x[-1])!r}" if x.size else "none"
            raise ValueError(
                f"{path!r}: the profile at t={float(time)!r} has {x.size} samples at x = "
                f"{first}, not one at each centre of the {n} cells of dx={dx!r} (x = "
                f"{centres[0]!r} to {centres[-1]!r}) its second line records: damaged or "
                "hand-edited?"
            )
    x = profiles[0][0].copy() if positions else centres
    H = np.stack([h for _, h, _ in profiles])
    known = all(u is not None for _, _, u in profiles)
    U = np.stack([u for _, _, u in profiles]) if known else None
    return x, H, U


def check_complete(path, times, profiles) -> None:
    """A profile that lacks positions the fullest profile has is missing rows."""
    n_most = max(range(len(profiles)), key=lambda n: profiles[n][0].size)
    ref = profiles[n_most][0]
    for n, (x, _, _) in enumerate(profiles):
        if x.size < ref.size and np.all(np.isin(x, ref)):
            lost = ref[~np.isin(ref, x)]
            raise ValueError(
                f"{path!r}: the profile at t={float(times[n])!r} lacks {lost.size} of the "
                f"{ref.size} positions of the profile at t={float(times[n_most])!r} (first "
                f"missing: x={float(lost[0])!r}): rows are missing (truncated?); give every time "
                "the same positions, with h = 0 where the material has not reached."
            )


def check_coverage(path, times, profiles, centres, dx, units) -> None:
    """Every profile spans the grid: none is padded with h = 0 or with its first value."""
    last = centres[-1] - 1e-9 * max(1.0, centres[-1])
    first = centres[0] + dx * (1 + 1e-9)
    extent = max(float(x[-1]) for x, _, _ in profiles)
    for time, (x, _, _) in zip(times, profiles, strict=True):
        if x[-1] < last:
            raise ValueError(
                f"{path!r}: the profile at t={float(time)!r} ends at x={float(x[-1])!r}, short "
                f"of the others, which reach x={extent!r}{units}: it is incomplete (truncated?) "
                "and would be padded with h = 0; give every time samples over the whole extent, "
                "with h = 0 where the material has not reached."
            )
        if x[0] > first:
            raise ValueError(
                f"{path!r}: the profile at t={float(time)!r} starts at x={float(x[0])!r}{units}, "
                f"more than one cell (dx={dx!r}) from the wall; give every time samples from the "
                "wall on."
            )


def beyond_the_grid(path, times, profiles, end, units) -> str | None:
    """What the grid ending at ``end`` leaves out: samples beyond it that hold material
    (the last bin of cell-centred data, whose centre lies half a cell past the grid's
    last face), as a warning's message; None when they are dry or there are none."""
    wet = [
        (n, np.flatnonzero((x > end * (1 + 1e-9)) & (h > 0)))
        for n, (x, h, _) in enumerate(profiles)
    ]
    wet = [(n, i) for n, i in wet if i.size]
    if not wet:
        return None
    n, i = max(((n, i[np.argmax(profiles[n][1][i])]) for n, i in wet),
               key=lambda ni: profiles[ni[0]][1][ni[1]])  # fmt: skip
    x, h = profiles[n][0][i], profiles[n][1][i]
    return (
        f"{path!r}: the uniform grid ends at x={end:.6g}{units}, the last face of its cells, "
        f"and samples beyond it hold material in {len(wet)} of {len(profiles)} profiles (h="
        f"{float(h):.6g} at x={float(x):.6g}, t={float(times[n]):.6g}), which the trajectory "
        "leaves out: it holds less material than the file. Add a sample with h = 0 one spacing "
        "beyond the last position, so that the grid reaches past it."
    )


def grid_size(path, times, profiles, extent, dx, given) -> int:
    """The number of cells, refused beyond :data:`MAX_GRID_VALUES` before allocating."""
    ratio = extent / dx
    n_values = ratio * times.size
    if not (math.isfinite(n_values) and n_values <= MAX_GRID_VALUES):
        if given:
            why = f"the dx={dx!r} given"
        else:
            n, i = min(
                (
                    (n, int(np.argmin(np.diff(x))))
                    for n, (x, _, _) in enumerate(profiles)
                    if x.size > 1
                ),
                key=lambda ni: profiles[ni[0]][0][ni[1] + 1] - profiles[ni[0]][0][ni[1]],
            )
            x = profiles[n][0]
            why = (
                f"the finest spacing of the data, dx={dx!r} (between x={float(x[i])!r} and "
                f"x={float(x[i + 1])!r} at t={float(times[n])!r})"
            )
        raise ValueError(
            f"{path!r}: laying the profiles on a uniform grid of {why} up to x={extent!r} "
            f"needs {times.size} x {ratio:.3g} = {n_values:.3g} values per array, beyond the "
            f"limit of {MAX_GRID_VALUES:.3g} (skgranular.core.trajectory.MAX_GRID_VALUES); pass a "
            "coarser dx."
        )
    return int(math.floor(ratio + 1e-6))


def second_line(path: str) -> str:
    """The second line of a text file (empty when it has none)."""
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        fh.readline()
        return fh.readline()


def _json_record(path: str, second: str, pattern: re.Pattern, what: str) -> dict | None:
    """The JSON object ``pattern`` finds on the second line, or None when it is absent."""
    match = pattern.search(second)
    if match is None:
        return None
    text = match.group(1)
    try:
        record = json.loads(text)
    except ValueError as exc:
        raise ValueError(
            f"{path!r}: the {what} its second line records, {text!r}, is not valid JSON ({exc})."
        ) from None
    return record


def _record_number(path, what, record, key, *, integral=False, optional=False):
    value = record[key]
    if value is None and optional:
        return None
    kind = int if integral else (int, float)
    if not (
        isinstance(value, kind)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and 0 < value <= MAX_ABS_VALUE
    ):
        expected = "a positive integer" if integral else "a positive finite number"
        raise ValueError(
            f"{path!r}: the {what} its second line records gives {key}={value!r}, not {expected}."
        )
    return value


def _record_keys(path, what, record, keys) -> None:
    if not isinstance(record, dict) or set(record) != set(keys):
        got = sorted(record) if isinstance(record, dict) else record
        raise ValueError(
            f"{path!r}: the {what} its second line records must have the keys "
            f"{sorted(keys)}, got {got!r}."
        )


def recorded_grid(path: str, second: str) -> dict | None:
    """The grid a CSV written by skgranular records (``dx`` in the model's units and the
    number of cells), checked; None for a CSV that records none (older ones)."""
    record = _json_record(path, second, RECORDED_GRID, "grid")
    if record is None:
        return None
    _record_keys(path, "grid", record, ("dx", "n_cells"))
    return {
        "dx": float(_record_number(path, "grid", record, "dx")),
        "n_cells": _record_number(path, "grid", record, "n_cells", integral=True),
    }


def recorded_rest(path: str, second: str) -> float | None:
    """The time of rest a CSV written by skgranular records, in the file's units of time,
    checked; None where it records none (older CSVs) or records that the run never came
    to rest."""
    record = _json_record(path, second, RECORDED_REST, "time of rest")
    if record is None:
        if second.startswith(CSV_MARKER) and "; rest " in second:
            raise ValueError(
                f"{path!r}: the time of rest its second line records ('; rest {{...}}') "
                "cannot be read: damaged or hand-edited?"
            )
        return None
    _record_keys(path, "time of rest", record, ("t_rest",))
    if record["t_rest"] == 0 and not isinstance(record["t_rest"], bool):
        return 0.0  # at rest from the start
    value = _record_number(path, "time of rest", record, "t_rest", optional=True)
    return None if value is None else float(value)


def recorded_scaled_column(path: str, second: str) -> dict | None:
    """The column and grid a CSV in the model's units records (``units="scaled"``),
    checked: ``{"column_width", "aspect_ratio", "grid"}``; None for a CSV that does not
    say it is in the model's units (older ones, and CSVs from elsewhere).  A CSV that
    says so but whose records are missing or unreadable is an error."""
    if not (second.startswith(CSV_MARKER) and SCALED_UNITS in second):
        return None
    what = "column"
    record = _json_record(path, second, SCALED_COLUMN, what)
    grid = recorded_grid(path, second)
    if record is None or grid is None:
        missing = "column ('; scaled column {...}')" if record is None else "grid ('; grid {...}')"
        raise ValueError(
            f"{path!r} says it is in the model's units ({SCALED_UNITS}) but its second line "
            f"records no {missing}: damaged or hand-edited?"
        )
    _record_keys(path, what, record, ("column_width", "aspect_ratio"))
    return {
        "column_width": float(_record_number(path, what, record, "column_width")),
        "aspect_ratio": _record_number(path, what, record, "aspect_ratio", optional=True),
        "grid": grid,
    }


def recorded_column(path: str, second: str) -> dict:
    """The column a CSV in physical units records on its second line, checked: a record
    that is missing or unreadable is an error, not a width guessed from the profiles."""
    record = _json_record(path, second, RECORDED_COLUMN, "column")
    if record is None:
        raise ValueError(
            f"{path!r} says it is in {PHYSICAL_UNITS} but its second line records no column "
            "('; column {...}'), which the scaling needs: damaged or hand-edited?"
        )
    try:
        PhysicalColumn.from_dict(record)
    except (TypeError, ValueError) as exc:
        text = RECORDED_COLUMN.search(second).group(1)
        raise ValueError(
            f"{path!r}: the column its second line records, {text!r}, is not a column: {exc}"
        ) from None
    return record


def check_recorded_units(path: str, given: dict) -> dict | None:
    """A CSV that says it is in seconds and metres (written with ``units="physical"``)
    is read only with ``h0``, and with the height, angles and ``g`` it records: read as
    scaled, or scaled with another column, it would be silently wrong.  Returns the
    column the file records (a record that is missing or unreadable is an error, see
    :func:`recorded_column`), or None for a CSV that is not in physical units."""
    second = second_line(path)
    if not (second.startswith(CSV_MARKER) and PHYSICAL_UNITS in second):
        return None
    record = recorded_column(path, second)
    held = {
        k: v
        for k, v in record.items()
        if k in given and isinstance(v, (int, float)) and not isinstance(v, bool)
    }
    names = {"height": "h0"}
    if given["height"] is None:
        hint = ", ".join(f"{names.get(k, k)}={v!r}" for k, v in held.items())
        raise ValueError(
            f"{path!r} is in seconds and metres (its second line says {PHYSICAL_UNITS}), not in "
            "the model's units: load it with h0, the column height in metres, and the "
            "column's friction angles and g" + (f" ({hint})." if hint else ".")
        )
    for key, value in held.items():
        if not math.isclose(given[key], value, rel_tol=1e-9):
            name = names.get(key, key)
            raise ValueError(
                f"{name}={given[key]!r} differs from the {name}={value!r} of the column "
                f"{path!r} records (its second line): scaled with it, the profiles would be "
                f"wrong; load it with {name}={value!r}."
            )
    return record
