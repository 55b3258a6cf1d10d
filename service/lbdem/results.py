"""Reading result files (DESIGN.md 4b): NumPy arrays and plain objects, never h5py handles.

Files still being written can be read: the solver writes in HDF5's single-writer /
multiple-reader mode, so files are opened as SWMR readers (plain read-only for files written
otherwise), without file locking; a read that catches the writer mid-flush is retried, and
series of unequal length (a row being appended) are cut to the rows every series has.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import h5py
import numpy as np

T = TypeVar("T")

#: Series that hold wall-clock measurements, not physics; comparisons leave them out.
WALL_CLOCK_SERIES = frozenset({"wall_time"})


def _plain(value: Any) -> Any:
    """An HDF5 attribute value as a plain Python value."""
    if isinstance(value, bytes):
        return value.decode(errors="replace")
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()] if value.dtype.kind in "SO" else value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _open(path: str | Path) -> h5py.File:
    """Open as an SWMR reader, or plainly where the file was not written for SWMR."""
    try:
        return h5py.File(path, "r", swmr=True, locking=False)
    except FileNotFoundError:
        raise
    except OSError:
        return h5py.File(path, "r", locking=False)


def _read(path: str | Path, reader: Callable[[h5py.File], T], attempts: int = 5) -> T:
    """Read a file, retrying a read that meets the writer mid-flush."""
    for attempt in range(attempts):
        try:
            with _open(path) as f:
                return reader(f)
        except FileNotFoundError:
            raise
        except (OSError, KeyError, RuntimeError):
            if attempt == attempts - 1:
                raise
            time.sleep(0.1 * (attempt + 1))
    raise AssertionError("unreachable")


def read_attributes(path: str | Path) -> dict[str, Any]:
    """Root attributes plus ``lattice`` (the /lattice attributes)."""

    def reader(f: h5py.File) -> dict[str, Any]:
        attrs = {k: _plain(v) for k, v in f.attrs.items()}
        if "lattice" in f:
            attrs["lattice"] = {k: _plain(v) for k, v in f["lattice"].attrs.items()}
        return attrs

    return _read(path, reader)


def _series(f: h5py.File, names: list[str] | None) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    if "series" not in f:
        return {}, {}
    group = f["series"]
    wanted = [n for n in group if names is None or n in names]
    data = {n: np.asarray(group[n][...]) for n in wanted}
    units = {n: str(_plain(group[n].attrs.get("unit", ""))) for n in wanted}
    if data:
        rows = min(len(a) for a in data.values())
        data = {n: a[:rows] for n, a in data.items()}
    return data, units


def read_series(
    path: str | Path, names: list[str] | None = None
) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The /series datasets (all, or the named ones) and their units, cut to equal rows."""
    return _read(path, lambda f: _series(f, names))


def read_profiles(path: str | Path) -> dict[str, np.ndarray]:
    """The /profiles datasets (y, step, velocity, ...), rows cut to what step has."""

    def reader(f: h5py.File) -> dict[str, np.ndarray]:
        if "profiles" not in f:
            return {}
        data = {n: np.asarray(f["profiles"][n][...]) for n in f["profiles"]}
        if "step" in data:
            rows = len(data["step"])
            for name, array in data.items():
                if name not in ("y", "step") and array.ndim >= 1:
                    rows = min(rows, len(array))
            data = {n: (a if n == "y" or a.ndim == 0 else a[:rows]) for n, a in data.items()}
        return data

    return _read(path, reader)


def read_species(path: str | Path) -> dict[str, Any] | None:
    """The /species datasets and attributes (M1, M2, M3, phi_rcp), or None without particles."""

    def reader(f: h5py.File) -> dict[str, Any] | None:
        if "species" not in f:
            return None
        group = f["species"]
        out: dict[str, Any] = {n: np.asarray(group[n][...]) for n in group}
        out.update({k: _plain(v) for k, v in group.attrs.items()})
        return out

    return _read(path, reader)


def read_timing(path: str | Path) -> dict[str, Any]:
    """The /timing datasets and attributes as plain values."""

    def reader(f: h5py.File) -> dict[str, Any]:
        if "timing" not in f:
            return {}
        group = f["timing"]
        out: dict[str, Any] = {k: _plain(v) for k, v in group.attrs.items()}
        for name in group:
            if isinstance(group[name], h5py.Dataset):
                out[name] = _plain(np.asarray(group[name][...]))
        return out

    return _read(path, reader)


@dataclass
class Result:
    """Everything basic in one result file."""

    attributes: dict[str, Any]
    series: dict[str, np.ndarray]
    units: dict[str, str]
    profiles: dict[str, np.ndarray]
    species: dict[str, Any] | None
    timing: dict[str, Any] = field(default_factory=dict)


def read_result(path: str | Path) -> Result:
    """Read attributes, series, profiles, species and timing of one file."""
    series, units = read_series(path)
    return Result(
        attributes=read_attributes(path),
        series=series,
        units=units,
        profiles=read_profiles(path),
        species=read_species(path),
        timing=read_timing(path),
    )


@dataclass
class Difference:
    """One dataset that differs between two results."""

    name: str
    reason: str
    max_abs: float | None = None
    max_rel: float | None = None
    first_row: int | None = None


def _compare_arrays(
    name: str, a: np.ndarray, b: np.ndarray, rtol: float, atol: float
) -> Difference | None:
    if a.shape != b.shape:
        return Difference(name, f"shape {a.shape} != {b.shape}")
    if a.size == 0:
        return None
    if a.dtype.kind not in "fiu" or b.dtype.kind not in "fiu":
        return None if np.array_equal(a, b) else Difference(name, "values differ")
    fa, fb = a.astype(np.float64), b.astype(np.float64)
    close = np.isclose(fa, fb, rtol=rtol, atol=atol, equal_nan=True)
    if rtol == 0 and atol == 0:
        close = (fa == fb) | (np.isnan(fa) & np.isnan(fb))
    if bool(close.all()):
        return None
    with np.errstate(invalid="ignore", divide="ignore"):
        diff = np.abs(fa - fb)
        rel = diff / np.maximum(np.abs(fa), np.abs(fb))
    bad = ~close
    first = int(np.argwhere(bad.reshape(bad.shape[0], -1).any(axis=1))[0][0]) if bad.ndim else 0
    return Difference(
        name,
        "values differ",
        max_abs=float(np.nanmax(np.where(bad, diff, 0.0))),
        max_rel=float(np.nanmax(np.where(bad, rel, 0.0))),
        first_row=first,
    )


def compare_results(
    a: str | Path, b: str | Path, rtol: float = 0.0, atol: float = 0.0
) -> list[Difference]:
    """Series (wall-clock ones aside) and profiles that differ; empty when the files agree.

    With rtol = atol = 0 the comparison is exact (bitwise for the same dtype, NaN equals NaN).
    """
    out: list[Difference] = []
    series_a, _ = read_series(a)
    series_b, _ = read_series(b)
    prof_a, prof_b = read_profiles(a), read_profiles(b)
    for kind, da, db in (("series", series_a, series_b), ("profiles", prof_a, prof_b)):
        for name in sorted(set(da) | set(db)):
            if kind == "series" and name in WALL_CLOCK_SERIES:
                continue
            full = f"{kind}/{name}"
            if name not in da:
                out.append(Difference(full, "only in the second file"))
            elif name not in db:
                out.append(Difference(full, "only in the first file"))
            else:
                diff = _compare_arrays(full, da[name], db[name], rtol, atol)
                if diff is not None:
                    out.append(diff)
    return out
