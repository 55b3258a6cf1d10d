"""Reading result files (DESIGN.md 4b, solver/RESULT.md): NumPy arrays and plain objects,
never h5py handles.

Files still being written can be read: the solver writes in HDF5's single-writer /
multiple-reader mode, so files are opened as SWMR readers (plain read-only for files written
otherwise), without file locking; a read that catches the writer mid-flush is retried, and
datasets of unequal length (a row being appended) are cut to the rows every one of them has.
A run killed with SIGKILL leaves a file that opens the same way, with status ``running``.
"""

from __future__ import annotations

import ctypes
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar

import h5py
import numpy as np
import yaml
from tenacity import (
    retry,
    retry_if_exception_type,
    retry_if_not_exception_type,
    stop_after_attempt,
    wait_incrementing,
)

T = TypeVar("T")

#: Series that hold wall-clock measurements, not physics; comparisons leave them out.
WALL_CLOCK_SERIES = frozenset({"wall_time"})


class _CaseLoader(yaml.SafeLoader):
    """YAML as the solver writes it: 1e-10 (no dot) is a float, as in YAML 1.2."""


_CaseLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _plain(value: Any) -> Any:
    """An HDF5 attribute value as a plain Python value."""
    if isinstance(value, bytes):
        return value.decode(errors="replace")
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()] if value.dtype.kind in "SO" else value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


#: HDF5 reads a checksummed metadata block of an SWMR file up to 100 times by default, waiting
#: between attempts from 1 ns doubling up to an hour each. A SIGKILL can tear an object header
#: the writer was updating (the kernel ends a write short at a page boundary once a fatal signal
#: is pending); its checksum then never comes right and the reader waited for hours (a dataset
#: of a killed run, 2026-12-21). 16 attempts wait about 65 us in all; a read that still fails
#: raises, and _mid_flush reads it again 0.1 s later, then lets the error stand.
SWMR_READ_ATTEMPTS = 16


@lru_cache(maxsize=1)
def _hdf5() -> ctypes.CDLL | None:
    """The HDF5 library h5py runs on (already loaded, so its property-list ids are valid), for
    the one call h5py does not wrap; None where it cannot be found."""
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "/libhdf5" in line and "_hl" not in line}
        for path in sorted(paths):
            lib = ctypes.CDLL(path)
            lib.H5Pset_metadata_read_attempts.argtypes = [ctypes.c_int64, ctypes.c_uint]
            lib.H5Pset_metadata_read_attempts.restype = ctypes.c_int
            return lib
    except (OSError, AttributeError):
        pass
    return None


def _swmr_file(path: str | Path) -> h5py.File:
    """path as an SWMR reader without file locking, its metadata read SWMR_READ_ATTEMPTS times."""
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_libver_bounds(h5py.h5f.LIBVER_EARLIEST, h5py.h5f.LIBVER_LATEST)
    fapl.set_file_locking(False, True)
    lib = _hdf5()
    if lib is not None:
        lib.H5Pset_metadata_read_attempts(fapl.id, SWMR_READ_ATTEMPTS)
    flags = h5py.h5f.ACC_RDONLY | h5py.h5f.ACC_SWMR_READ
    return h5py.File(h5py.h5f.open(os.fsencode(str(path)), flags, fapl=fapl))


def torn(error: BaseException) -> bool:
    """Whether a read failed on a metadata block whose checksum never came right: an object
    header a SIGKILL tore (SWMR_READ_ATTEMPTS), not a read that met the writer mid-flush."""
    return "incorrect metadata checksum" in str(error)


def open_swmr(path: str | Path) -> h5py.File:
    """A result file as h5py.File, as this module reads it (SWMR, no locking, HDF5's metadata
    reads bounded): for callers that read datasets this module does not."""
    return _open(path)


def _open(path: str | Path) -> h5py.File:
    """Open as an SWMR reader, or plainly where the file was not written for SWMR."""
    if not Path(path).exists():
        raise FileNotFoundError(f"no such result file: {path}")
    try:
        return _swmr_file(path)
    except FileNotFoundError:
        raise
    except OSError:
        return h5py.File(path, "r", locking=False)


#: A read that meets the writer mid-flush fails with one of h5py's errors (OSError, KeyError,
#: RuntimeError); it is read again, up to 5 times over a second (0.1, 0.2, 0.3, 0.4 s apart),
#: and then the last error stands. A file that is not there is not read again.
_mid_flush = retry(
    retry=retry_if_exception_type((OSError, KeyError, RuntimeError))
    & retry_if_not_exception_type(FileNotFoundError),
    stop=stop_after_attempt(5),
    wait=wait_incrementing(start=0.1, increment=0.1),
    reraise=True,
)


@_mid_flush
def _read(path: str | Path, reader: Callable[[h5py.File], T]) -> T:
    """Read a file, again where the read meets the writer mid-flush."""
    with _open(path) as f:
        return reader(f)


def _attributes(f: h5py.File) -> dict[str, Any]:
    attrs = {k: _plain(v) for k, v in f.attrs.items()}
    if "lattice" in f:
        attrs["lattice"] = {k: _plain(v) for k, v in f["lattice"].attrs.items()}
    return attrs


def read_attributes(path: str | Path) -> dict[str, Any]:
    """Root attributes plus ``lattice`` (the /lattice attributes)."""
    return _read(path, _attributes)


def parse_case(text: str) -> dict[str, Any]:
    """The ``case`` attribute (the resolved case as YAML) as a mapping; {} when empty."""
    case = yaml.load(text, Loader=_CaseLoader) if text else None  # noqa: S506 (a SafeLoader)
    if case is None:
        return {}
    if not isinstance(case, dict):
        raise ValueError("the result's case attribute is not a YAML mapping")
    return case


def read_case(path: str | Path) -> dict[str, Any]:
    """The resolved case the solver ran (every key with the value it used)."""
    return parse_case(str(read_attributes(path).get("case", "")))


def read_status(path: str | Path) -> tuple[str, str]:
    """(status, message): ``running`` while the run goes on and after a kill."""
    attrs = read_attributes(path)
    return str(attrs.get("status", "")), str(attrs.get("message", ""))


#: Files before solver 0.6 name a dataset's unit ``unit`` in this spelling; the reader gives every
#: unit in the CF conventions' (UDUNITS) spelling of the ``units`` attribute that 0.6 writes.
LEGACY_UNITS = {"m/s": "m s-1", "kg m/s": "kg m s-1", "1/s": "s-1", "kg/m^3": "kg m-3", "m^2": "m2"}


def _unit(obj: h5py.Dataset | h5py.Group) -> str:
    if "units" in obj.attrs:
        return str(_plain(obj.attrs["units"]))
    old = str(_plain(obj.attrs.get("unit", "")))
    return LEGACY_UNITS.get(old, old)


def _cut(data: dict[str, np.ndarray], rows: int, fixed: frozenset[str]) -> dict[str, np.ndarray]:
    return {n: (a if n in fixed or a.ndim == 0 else a[:rows]) for n, a in data.items()}


def _series(f: h5py.File, names: list[str] | None) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    if "series" not in f:
        return {}, {}
    group = f["series"]
    wanted = [n for n in group if names is None or n in names]
    data = {n: np.asarray(group[n][...]) for n in wanted}
    units = {n: _unit(group[n]) for n in wanted}
    if data:
        rows = min(len(a) for a in data.values())
        data = _cut(data, rows, frozenset())
    return data, units


def read_series(
    path: str | Path, names: list[str] | None = None
) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The /series datasets (all, or the named ones) and their units, cut to equal rows."""
    return _read(path, lambda f: _series(f, names))


#: /profiles datasets with one value per bin, not one row per profile.
_PROFILE_FIXED = frozenset({"y"})


def _profiles(f: h5py.File) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    if "profiles" not in f:
        return {}, {}
    group = f["profiles"]
    data = {n: np.asarray(group[n][...]) for n in group}
    units = {n: _unit(group[n]) for n in group}
    if "step" in data:
        rows = min(len(a) for n, a in data.items() if n not in _PROFILE_FIXED and a.ndim >= 1)
        data = _cut(data, rows, _PROFILE_FIXED)
    return data, units


def read_profiles(path: str | Path) -> dict[str, np.ndarray]:
    """The /profiles datasets (y, step, velocity, phi, phi_j), rows cut to equal length."""
    return _read(path, _profiles)[0]


def read_profile_units(path: str | Path) -> dict[str, str]:
    """The unit of each /profiles dataset."""
    return _read(path, _profiles)[1]


def _species_units(text: str) -> dict[str, str]:
    """The /species group's ``attribute_units`` ("M1: m, M2: m2, M3 and phi_rcp and
    volume_fraction: 1"; ``unit`` before 0.6), as a map."""
    out: dict[str, str] = {}
    for part in text.split(","):
        names, sep, unit = part.partition(":")
        if sep:
            for name in names.split(" and "):
                out[name.strip()] = LEGACY_UNITS.get(unit.strip(), unit.strip())
    return out


def _species(f: h5py.File) -> dict[str, Any] | None:
    if "species" not in f:
        return None
    group = f["species"]
    out: dict[str, Any] = {n: np.asarray(group[n][...]) for n in group}
    units = {n: _unit(group[n]) for n in group}
    for key, value in group.attrs.items():
        if key in ("unit", "attribute_units"):
            units.update(_species_units(str(_plain(value))))
        else:
            out[key] = _plain(value)
    out["units"] = units
    return out


def read_species(path: str | Path) -> dict[str, Any] | None:
    """The species table, or None without particles.

    ``radius`` (m), ``count``, ``number_fraction``, ``bulk_volume_fraction`` (K each),
    ``M1`` (m), ``M2`` (m^2), ``M3``, ``phi_rcp``, ``volume_fraction``, and ``units`` (the
    unit of each of them, as the file gives it).
    """
    return _read(path, _species)


def _timing(f: h5py.File) -> dict[str, Any]:
    if "timing" not in f:
        return {}
    group = f["timing"]
    out: dict[str, Any] = {k: _plain(v) for k, v in group.attrs.items()}
    for name in group:
        if isinstance(group[name], h5py.Dataset):
            out[name] = _plain(np.asarray(group[name][...]))
    return out


def read_timing(path: str | Path) -> dict[str, Any]:
    """The /timing datasets and attributes as plain values."""
    return _read(path, _timing)


def _snapshot_index(f: h5py.File) -> dict[str, Any]:
    if "snapshots" not in f or "step" not in f["snapshots"]:
        return {}
    group = f["snapshots"]
    steps = np.asarray(group["step"][...])
    datasets: dict[str, tuple[int, ...]] = {}
    units: dict[str, str] = {}

    def visit(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset) and name != "step":
            datasets[name] = tuple(int(n) for n in obj.shape)
            units[name] = _unit(obj)

    group.visititems(visit)
    # A snapshot counts once every per-snapshot dataset has its row.
    per_snapshot = [s[0] for n, s in datasets.items() if _per_snapshot(n) and s]
    rows = min([len(steps), *per_snapshot])
    return {"step": steps[:rows], "datasets": datasets, "units": units}


def _per_snapshot(name: str) -> bool:
    """Datasets with a row per snapshot (id, radius and species hold one value per particle)."""
    return name.startswith("fields/") or name.split("/")[-1] in {
        "position",
        "velocity",
        "angular_velocity",
    }


def read_snapshot_index(path: str | Path) -> dict[str, Any]:
    """What /snapshots holds: ``step`` (S), ``datasets`` (name: shape), ``units``; {} if none."""
    return _read(path, _snapshot_index)


def read_particle_snapshot(path: str | Path, step: int | None = None) -> dict[str, Any]:
    """One particle snapshot (the last, or the one at ``step``): ``step``, ``id``, ``radius``,
    ``species`` (N), ``position``, ``velocity``, ``angular_velocity`` (N x 3), in particle id order.
    """

    def reader(f: h5py.File) -> dict[str, Any]:
        index = _snapshot_index(f)
        if not index or "particles/position" not in index["datasets"]:
            raise LookupError(f"{path}: the result has no particle snapshots")
        steps = index["step"]
        if len(steps) == 0:
            raise LookupError(f"{path}: the result has no particle snapshot yet")
        rows = np.nonzero(steps == step)[0] if step is not None else [len(steps) - 1]
        if len(rows) == 0:
            raise LookupError(f"{path}: no particle snapshot at step {step}")
        row = int(rows[0])
        group = f["snapshots/particles"]
        out: dict[str, Any] = {"step": int(steps[row])}
        for name in group:
            ds = group[name]
            out[name] = np.asarray(ds[row] if _per_snapshot(name) else ds[...])
        return out

    return _read(path, reader)


@dataclass
class Result:
    """Everything but the snapshots' contents in one result file, read at one moment."""

    attributes: dict[str, Any]
    series: dict[str, np.ndarray]
    units: dict[str, str]
    profiles: dict[str, np.ndarray]
    species: dict[str, Any] | None
    timing: dict[str, Any] = field(default_factory=dict)
    profile_units: dict[str, str] = field(default_factory=dict)
    case: dict[str, Any] = field(default_factory=dict)
    snapshots: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    @property
    def status(self) -> str:
        """running (also after a kill), completed, stopped, unstable or failed."""
        return str(self.attributes.get("status", ""))

    @property
    def message(self) -> str:
        """What ended the run."""
        return str(self.attributes.get("message", ""))

    @property
    def width(self) -> float:
        """W (m): the case's domain.width, else the lattice's ny dx."""
        width = self.case.get("domain", {}).get("width")
        if width is None:
            lattice = self.attributes.get("lattice", {})
            if "ny" not in lattice or "dx" not in lattice:
                raise LookupError("the result gives no channel width (case domain.width)")
            width = lattice["ny"] * lattice["dx"]
        return float(width)


def read_result(path: str | Path) -> Result:
    """Read attributes, series, profiles, species, timing, case and snapshot index at once."""

    def reader(f: h5py.File) -> Result:
        attributes = _attributes(f)
        series, units = _series(f, None)
        profiles, profile_units = _profiles(f)
        return Result(
            attributes=attributes,
            series=series,
            units=units,
            profiles=profiles,
            species=_species(f),
            timing=_timing(f),
            profile_units=profile_units,
            case=parse_case(str(attributes.get("case", ""))),
            snapshots=_snapshot_index(f),
            path=Path(path),
        )

    return _read(path, reader)


@dataclass
class Difference:
    """One dataset that differs between two results."""

    name: str
    reason: str
    max_abs: float | None = None
    max_rel: float | None = None
    first_row: int | None = None


def _magnitude(x: np.ndarray) -> float:
    """The largest finite magnitude of a numeric array (0 for none)."""
    if x.dtype.kind not in "fiu" or x.size == 0:
        return 0.0
    finite = np.abs(x[np.isfinite(x)].astype(np.float64))
    return float(finite.max()) if finite.size else 0.0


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
    a: str | Path,
    b: str | Path,
    rtol: float = 0.0,
    atol: float = 0.0,
    skip: frozenset[str] | set[str] = frozenset(),
    scaled: bool = False,
) -> list[Difference]:
    """Series (wall-clock ones aside) and profiles that differ; empty when the files agree.

    With rtol = atol = 0 the comparison is exact (bitwise for the same dtype, NaN equals NaN).
    ``skip`` names datasets ("momentum_error" or "series/momentum_error") left out; with
    ``scaled`` each dataset's atol grows by rtol times its largest magnitude in b, so values
    near zero in a dataset of large ones are compared at that dataset's scale.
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
            if name in skip or full in skip:
                continue
            if name not in da:
                out.append(Difference(full, "only in the second file"))
            elif name not in db:
                out.append(Difference(full, "only in the first file"))
            else:
                tol = atol + (rtol * _magnitude(db[name]) if scaled else 0.0)
                diff = _compare_arrays(full, da[name], db[name], rtol, tol)
                if diff is not None:
                    out.append(diff)
    return out
