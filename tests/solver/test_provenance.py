"""Where a result comes from (issue 24, item 5): every result names the solver's version and
commit, its compile line, the PETSc, HDF5 and MPI it runs on, the host and the run's start and
end; `lbdem -version` prints the same. Each is held to an independent source: the header the
version is defined in, git, pkg-config, the HDF5 header, ompi_info, the clock."""

from __future__ import annotations

import json
import re
import socket
import subprocess
from datetime import UTC, datetime

import h5py

from conftest import MPI_ENV, REPO, SOLVER, channel_case, run_case

PROVENANCE = (
    "solver_version",
    "git_commit",
    "build_flags",
    "petsc_version",
    "hdf5_version",
    "mpi_version",
    "host",
)


def text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def version_line() -> dict:
    out = subprocess.run(
        [str(SOLVER), "-version"],
        env=MPI_ENV | {"PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])  # after PETSc's own banner


def test_result_names_where_it_comes_from(tmp_path):
    before = datetime.now(UTC).replace(microsecond=0)
    run = run_case(channel_case(steps=20), tmp_path)
    after = datetime.now(UTC)
    assert run.returncode == 0, run.stderr
    with h5py.File(run.result, "r") as f:
        attrs = {
            k: text(v) for k, v in f.attrs.items() if k in PROVENANCE + ("started_at", "ended_at")
        }
    header = (REPO / "solver" / "src" / "provenance.h").read_text()
    assert attrs["solver_version"] == re.search(r'#define SOLVER_VERSION "([^"]+)"', header).group(
        1
    )
    commit = re.sub(r"-dirty-[0-9a-f]{12}$", "", attrs["git_commit"])
    assert (
        subprocess.run(
            ["git", "-C", str(REPO), "cat-file", "-e", f"{commit}^{{commit}}"], check=False
        ).returncode
        == 0
    ), commit
    assert "-ffp-contract=off" in attrs["build_flags"]  # DESIGN.md principle 3's flag
    petsc = subprocess.run(
        ["pkg-config", "--modversion", "PETSc"], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert attrs["petsc_version"] == petsc
    h5 = re.search(
        r'H5_VERS_INFO\s+"HDF5 library version: ([\d.]+)',
        open("/usr/include/hdf5/openmpi/H5public.h").read(),
    )
    assert attrs["hdf5_version"] == h5.group(1)
    ompi = subprocess.run(
        ["ompi_info", "--version"], capture_output=True, text=True, check=True
    ).stdout.split()
    assert attrs["mpi_version"].startswith(f"Open MPI {ompi[2]}")  # "Open MPI v4.1.4"
    assert attrs["host"] == socket.gethostname()
    started = datetime.strptime(attrs["started_at"], "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=UTC)
    ended = datetime.strptime(attrs["ended_at"], "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=UTC)
    assert before <= started <= ended <= after
    assert {k: version_line()[k] for k in PROVENANCE} == {k: attrs[k] for k in PROVENANCE}


def test_units_are_in_the_cf_spelling(tmp_path):
    """Every dataset's unit is the CF conventions' `units` attribute in UDUNITS spelling: products
    of symbols with integer powers ("m s-1"), no "/" or "^"; the velocity's is m s-1."""
    case = channel_case(steps=20)
    case["output"]["snapshot_interval"] = 10
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    token = re.compile(r"^(1|[A-Za-z]+(-?\d+)?)( [A-Za-z]+(-?\d+)?)*$")
    seen = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and obj.ndim >= 1 and obj.dtype.kind == "f":
            assert "unit" not in obj.attrs, name
            seen[name] = text(obj.attrs["units"])
            assert token.match(seen[name]), (name, seen[name])

    with h5py.File(run.result, "r") as f:
        f.visititems(visit)
    assert seen["series/mean_velocity"] == "m s-1" and seen["profiles/velocity"] == "m s-1"
    assert seen["series/eta_s"] == "Pa s" and seen["series/time"] == "s"
