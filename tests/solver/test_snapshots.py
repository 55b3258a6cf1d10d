"""Snapshots: the fluid fields and the particles in the result file, and the XDMF beside it,
read back through VTK's XDMF reader (the one ParaView uses); what a snapshot costs, and the XDMF
after a kill and a restart."""

from __future__ import annotations

import os
import random
import subprocess
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from lbdem.results import open_swmr

from conftest import MPI_ENV, SOLVER, channel_case, run_case, sigkill, start_run, write_case
from dem_cases import DX, dry_case
from suspension_cases import suspension_case

xdmf2 = pytest.importorskip("vtkmodules.vtkIOXdmf2")
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline  # noqa: E402


def read_xdmf(path):
    """Every time step of an XDMF file: {time: [blocks as dicts of arrays]}."""
    reader = xdmf2.vtkXdmfReader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    out = {}
    for t in times:
        reader.UpdateTimeStep(t)
        data = reader.GetOutputDataObject(0)
        blocks = (
            [data.GetBlock(k) for k in range(data.GetNumberOfBlocks())]
            if data.IsA("vtkMultiBlockDataSet")
            else [data]
        )
        out[t] = []
        for b in blocks:
            arrays = {
                b.GetPointData().GetArrayName(k): vtk_to_numpy(b.GetPointData().GetArray(k))
                for k in range(b.GetPointData().GetNumberOfArrays())
            }
            arrays["points"] = (
                vtk_to_numpy(b.GetPoints().GetData())
                if hasattr(b, "GetPoints") and b.GetPoints()
                else None
            )
            arrays["class"] = b.GetClassName()
            out[t].append(arrays)
    return out


@pytest.fixture(scope="module")
def channel(tmp_path_factory):
    case = channel_case(ny=16, nx=4, nz=4, steps=3000)
    case["output"].update(snapshot_interval=1000, profile_interval=1000)
    tmp = tmp_path_factory.mktemp("snap")
    runs = {}
    for ranks in (1, 3):
        run = run_case(case, tmp / f"r{ranks}", ranks=ranks, mpirun=ranks > 1)
        assert run.returncode == 0, run.stderr
        runs[ranks] = run.result
    return runs


def test_fields_agree_with_the_profiles(channel):
    """The velocity field averaged over x and z is the profile (a second path: the profile comes
    from the kernel's row sums, the field from the populations gathered on rank 0)."""
    with h5py.File(channel[1], "r") as f:
        u = f["snapshots/fields/velocity"][...]
        rho = f["snapshots/fields/density"][...]
        steps = f["snapshots/step"][...]
        prof = f["profiles/velocity"][...]
        prof_steps = f["profiles/step"][...]
    assert list(steps) == [0, 1000, 2000, 3000]
    assert u.shape == (4, 4, 16, 4, 3) and rho.shape == (4, 4, 16, 4)
    for s, step in enumerate(steps[1:], start=1):
        row = list(prof_steps).index(step)
        assert np.allclose(u[s, ..., 0].mean(axis=(0, 2)), prof[row], rtol=1e-12, atol=0)
    assert np.max(np.abs(u[0])) < 1e-12 * np.max(u[-1])  # starts at rest (to round-off)
    assert np.max(np.abs(u[-1, ..., 1:])) < 1e-12 * np.max(u[-1, ..., 0])  # flow along x only
    assert np.allclose(rho, 1000.0, rtol=1e-9)


def test_fields_do_not_depend_on_the_rank_count(channel):
    with h5py.File(channel[1], "r") as a, h5py.File(channel[3], "r") as b:
        for name in ("velocity", "density"):
            assert np.array_equal(
                a["snapshots/fields"][name][...], b["snapshots/fields"][name][...]
            )


def test_xdmf_opens_in_vtk_with_the_fields(channel):
    path = channel[1]
    steps = read_xdmf(path.with_suffix(".xdmf"))
    with h5py.File(path, "r") as f:
        u = f["snapshots/fields/velocity"][...]
        dt = f["lattice"].attrs["dt"]
    assert np.allclose(sorted(steps), [0, 1000 * dt, 2000 * dt, 3000 * dt], rtol=1e-12)
    for s, t in enumerate(sorted(steps)):
        (grid,) = steps[t]
        assert grid["class"] == "vtkImageData"
        assert np.array_equal(
            grid["velocity"], u[s].reshape(-1, 3)
        )  # x fastest, as VTK orders points


def test_particle_snapshots_open_in_vtk(tmp_path):
    positions = [(2e-6, 3e-6 + 4e-6 * k, 2e-6, 1.0e-6 if k % 2 else 1.4e-6) for k in range(8)]
    case = dry_case(
        16 * DX,
        100 * DX,
        16 * DX,
        walls="smooth",
        positions=[v for p in positions for v in p],
        velocities=[0.01, 0, 0] * 8,
    )
    case["run"] = {"steps": 300}
    case["output"] = {"series_interval": 100, "snapshot_interval": 100}
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    steps = read_xdmf(run.result.with_suffix(".xdmf"))
    with h5py.File(run.result, "r") as f:
        x = f["snapshots/particles/position"][...]
        radius = f["snapshots/particles/radius"][...]
    assert len(steps) == x.shape[0] == 4
    for s, t in enumerate(sorted(steps)):
        (cloud,) = steps[t]
        assert np.array_equal(cloud["points"], x[s])
        assert np.array_equal(cloud["radius"], radius)
    assert x[-1, 0, 0] > x[0, 0, 0]  # they moved


def test_suspension_snapshots_open_in_vtk(tmp_path):
    """A scene with fluid and particles: each time step is a spatial collection of the two."""
    sphere = [6 * DX, 8 * DX, 6 * DX, 2.5 * DX]
    case = suspension_case(12, 16, 12, sphere, walls="smooth", gradient=1e5, steps=30)
    case["output"]["snapshot_interval"] = 10
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    steps = read_xdmf(run.result.with_suffix(".xdmf"))
    with h5py.File(run.result, "r") as f:
        u = f["snapshots/fields/velocity"][...]
        x = f["snapshots/particles/position"][...]
    assert len(steps) == u.shape[0] == x.shape[0] == 4
    for s, t in enumerate(sorted(steps)):
        grid, cloud = steps[t]
        assert grid["class"] == "vtkImageData"
        assert np.array_equal(grid["velocity"], u[s].reshape(-1, 3))
        assert np.array_equal(cloud["points"], x[s])
    assert np.max(np.abs(u[-1])) > 0 and x[-1, 0, 0] > x[0, 0, 0]  # the flow carries the particle


def two_particles(steps, snapshot_interval, series_interval=10, **output):
    """The issue's scene: two particles between smooth walls, one snapshot every few steps."""
    positions = [4e-6, 5e-6, 4e-6, 1.0e-6, 4e-6, 12e-6, 4e-6, 1.2e-6]
    velocities = [0.01, 0, 0, 0, 0.01, 0]
    case = dry_case(16 * DX, 50 * DX, 16 * DX, "smooth", positions=positions, velocities=velocities)
    case["run"] = {"steps": steps}
    case["output"] = {"series_interval": series_interval, "snapshot_interval": snapshot_interval}
    case["output"].update(output)
    return case


def xdmf_times(path):
    """The XDMF parsed as XML: the time of each snapshot (the children of its one temporal
    collection)."""
    (collection,) = ET.parse(path).getroot().findall("./Domain/Grid")
    assert collection.get("CollectionType") == "Temporal"
    return [float(grid.find("Time").get("Value")) for grid in collection.findall("Grid")]


def snapshot_times(result):
    """The times of the snapshots the result file holds (read as an SWMR reader, so also while
    or after the run was killed)."""
    with open_swmr(result) as f:
        return list(f["snapshots/step"][...] * f["lattice"].attrs["dt"])


def bytes_written(case, workdir):
    """Run the solver on one rank: what its write calls passed to the kernel (wchar of
    /proc/PID/io, read once it has exited and before it is reaped)."""
    workdir.mkdir(parents=True)
    path = write_case(case, workdir / "case.yaml")
    with open(workdir / "stderr.txt", "w") as err:
        cmd = [str(SOLVER), str(path), "-output", str(workdir / "case.h5")]
        env = {**os.environ, **MPI_ENV}
        proc = subprocess.Popen(cmd, cwd=workdir, env=env, stdout=subprocess.DEVNULL, stderr=err)
        os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOWAIT)
        lines = Path(f"/proc/{proc.pid}/io").read_text().splitlines()
        io = dict(line.split(": ") for line in lines)
        assert proc.wait() == 0, (workdir / "stderr.txt").read_text()
    return int(io["wchar"])


N = 600  # snapshots of the shorter run, one every step; the longer run takes 4 N


@pytest.mark.skipif(not Path("/proc/self/io").exists(), reason="needs Linux's /proc/PID/io")
def test_a_snapshot_costs_the_same_at_any_count(tmp_path):
    """What a snapshot writes (its rows in the result file and its grid in the XDMF: the bytes of
    a run with snapshots less those of the same run without) is the same for N and 4 N snapshots,
    and so is the wall time per row from the first quarter of the run to the last. Rewriting
    the XDMF whole after each snapshot, as the solver did, made both grow with the count: 4 and
    about 6 times as much."""
    per_snapshot, size = {}, {}
    for n in (N, 4 * N):
        work = tmp_path / f"s{n}"
        written = bytes_written(two_particles(n, 1), work)
        written -= bytes_written(two_particles(n, 0), tmp_path / f"none{n}")
        per_snapshot[n] = written / (n + 1)
        size[n] = (work / "case.xdmf").stat().st_size / (n + 1)
        times = snapshot_times(work / "case.h5")
        assert len(times) == n + 1
        assert xdmf_times(work / "case.xdmf") == times  # every snapshot, at its time
    assert per_snapshot[4 * N] < 1.5 * per_snapshot[N], per_snapshot
    assert abs(size[4 * N] / size[N] - 1) < 0.03, size  # bytes per grid
    with h5py.File(tmp_path / f"s{4 * N}" / "case.h5", "r") as f:
        rows = np.diff(f["series/wall_time"][...])  # a row every 10 steps, each 10 snapshots
    quarter = rows.size // 4
    assert np.median(rows[-quarter:]) < 3 * np.median(rows[:quarter])  # loose: a loaded machine


def test_xdmf_is_whole_after_sigkill_at_random_moments(tmp_path):
    """Kill -9 at 10 random moments of a run that takes a snapshot every 5 steps (4001 in all),
    once its XDMF is there: each time the XDMF parses as XML and describes the snapshots of the
    result file at their times, all of them or all but the last (a grid follows its snapshot's
    step), and the last checkpoint continues to the same XDMF, byte for byte, as the run that
    never stopped."""
    case = two_particles(20000, 5, series_interval=50, checkpoint_interval=2000)
    reference = run_case(case, tmp_path / "reference")
    assert reference.returncode == 0, reference.stderr
    whole = reference.result.with_suffix(".xdmf").read_bytes()
    with h5py.File(reference.result, "r") as f:
        stepping = float(f["timing"].attrs["total"])  # about 0.5 s
    rng = random.Random(20261215)
    killed = 0
    for trial in range(10):
        work = tmp_path / f"kill{trial}"
        work.mkdir()
        proc = start_run(work, case, progress=False)
        xdmf = work / "case.xdmf"
        deadline = time.monotonic() + 60
        while not xdmf.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.001)  # the first snapshot is taken
        time.sleep(rng.uniform(0, stepping))
        killed += sigkill(proc)[1]
        times, grids = snapshot_times(work / "case.h5"), xdmf_times(xdmf)
        assert len(times) - len(grids) in (0, 1), (trial, len(times), len(grids))
        assert grids == times[: len(grids)], trial
        checkpoint = work / "case.h5.checkpoint.h5"
        if checkpoint.exists():
            resumed = run_case(case, work, args=("-restart", str(checkpoint)))
            assert resumed.returncode == 0, resumed.stderr
            assert xdmf.read_bytes() == whole, trial
    assert killed >= 6, "most kills must land while the run goes on"


def read_as_it_grows(path):
    """Read the file as an XML reader does, 4096 bytes at a time to its end, parsing as it goes
    (the file may grow meanwhile); the grids of the document, or the error."""
    parser = ET.XMLParser()
    try:
        with open(path, "rb", buffering=0) as f:
            while chunk := f.read(4096):
                parser.feed(chunk)
        root = parser.close()
    except ET.ParseError as e:
        return e
    return len(root.findall("./Domain/Grid/Grid"))


def test_xdmf_parses_while_the_run_appends(tmp_path):
    """Read the XDMF again and again while a run appends a snapshot every 800 steps (4001 in
    about 4 s here; a read of the grown file takes up to a second under load): every read is a
    whole document, with as many grids as the last read or more."""
    case = two_particles(3200000, 800, series_interval=8000)
    proc = start_run(tmp_path, case, progress=False)
    xdmf, seen = tmp_path / "case.xdmf", []
    while proc.poll() is None:
        if xdmf.exists():
            seen.append(read_as_it_grows(xdmf))
    assert proc.wait() == 0
    errors = [e for e in seen if isinstance(e, Exception)]
    assert not errors and len(seen) >= 5, (len(seen), errors[:3])
    assert seen == sorted(seen) and seen[-1] <= 4001


@pytest.mark.parametrize("scene", ["particles", "fluid"])
def test_restart_rewrites_the_xdmf_up_to_its_checkpoint(tmp_path, scene):
    """A run stopped at step 2250 (with snapshots every 100 steps; a particle scene takes one at
    its last step too) and continued from its checkpoint at 2000 leaves the same XDMF, byte for
    byte, as the run that never stopped: the grids after the checkpoint are dropped, the later
    ones appended."""
    if scene == "particles":
        case = two_particles(3000, 100, checkpoint_interval=1000)
    else:
        case = channel_case(ny=16, nx=4, nz=4, steps=3000)
        case["output"].update(snapshot_interval=100, checkpoint_interval=1000)
    whole = run_case(case, tmp_path / "whole")
    assert whole.returncode == 0, whole.stderr
    part = tmp_path / "part"
    stopped = run_case(case, part, args=("-run_steps", "2250"))
    assert stopped.returncode == 0, stopped.stderr
    # 0, 100, ..., 2200, and 2250 in a particle scene
    assert len(xdmf_times(part / "case.xdmf")) == (24 if scene == "particles" else 23)
    resumed = run_case(case, part, args=("-restart", str(part / "case.h5.checkpoint.h5")))
    assert resumed.returncode == 0, resumed.stderr
    assert (part / "case.xdmf").read_bytes() == (tmp_path / "whole" / "case.xdmf").read_bytes()
    times = snapshot_times(part / "case.h5")
    assert len(times) == 31 and xdmf_times(part / "case.xdmf") == times
