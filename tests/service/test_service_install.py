"""The package as a user installs it: ``pip install`` (not editable) into a fresh virtual
environment outside the checkout, run from a folder outside it, the solver given by
LBDEM_SOLVER. Its version, its shipped cases, its page and a job submitted end to end."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from service_helpers import BASE, ENV, REPO, SOLVER, free_port, needs_solver, wait_until

pytestmark = needs_solver

#: A clear-fluid periodic box under a pressure gradient: its mean velocity is G t / rho.
G, RHO, STEPS = 1.0e4, 1000.0, 100
BOX = {
    "name": "installed box",
    "domain": {"length": 3.2e-6, "width": 3.2e-6, "depth": 1.6e-6},
    "lattice": {"dx": 0.4e-6, "tau": 1.0},
    "fluid": {"density": RHO, "viscosity": 1.0e-6, "pressure_gradient": G},
    "walls": {"type": "none"},
    "run": {"steps": STEPS},
    "output": {"series_interval": 10},
}


@pytest.fixture(scope="module")
def installed() -> dict[str, Any]:
    """A fresh venv with the service pip-installed from service/, and a folder to work in,
    both outside the checkout; the environment a user would have (no PYTHONPATH)."""
    root = BASE / "installed"
    root.mkdir()
    venv = root / "venv"
    base_python = getattr(sys, "_base_executable", sys.executable)
    subprocess.run([base_python, "-m", "venv", str(venv)], check=True, timeout=120)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("LBDEM_")}
    env["LBDEM_SOLVER"] = str(SOLVER)
    pip = subprocess.run(
        [str(venv / "bin" / "pip"), "install", "--no-compile", str(REPO / "service")],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        cwd=root,
        check=False,
    )
    assert pip.returncode == 0, pip.stdout[-3000:] + pip.stderr[-3000:]
    work = root / "work"
    work.mkdir()
    return {"bin": venv / "bin", "env": env, "work": work, "root": root}


def run(installed: dict[str, Any], *args: str, **kw: Any) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(installed["bin"] / args[0]), *args[1:]],
        cwd=installed["work"],
        env=installed["env"],
        capture_output=True,
        text=True,
        timeout=120,
        **kw,
        check=False,
    )


def test_installed_outside_the_checkout(installed: dict[str, Any]) -> None:
    r = run(installed, "python", "-c", "import lbdem; print(lbdem.__file__)")
    location = Path(r.stdout.strip()).resolve()
    assert location.is_relative_to(installed["root"]) and not location.is_relative_to(REPO)


def test_version_names_the_package_and_the_solver(installed: dict[str, Any]) -> None:
    package = tomllib.loads((REPO / "service" / "pyproject.toml").read_text())["project"]
    source = (REPO / "solver" / "src" / "provenance.h").read_text()
    solver = re.search(r'#define SOLVER_VERSION "([^"]+)"', source)
    assert solver is not None
    r = run(installed, "lbdem", "--version")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == f"lbdem {package['version']}"
    version = re.fullmatch(r"solver (\S+) \(commit (\S+), (.+)\)", lines[1])
    assert version is not None, lines
    assert version.group(1) == solver.group(1) and version.group(3) == str(SOLVER.resolve())
    commit = re.sub(r"-dirty-[0-9a-f]{12}$", "", version.group(2))  # the commit built from
    assert (
        subprocess.run(["git", "-C", str(REPO), "cat-file", "-e", commit], check=False).returncode
        == 0
    )


@pytest.fixture(scope="module")
def served(installed: dict[str, Any], redis_server: Any) -> Iterator[str]:
    """The API and a worker of the installed package, started by its own `lbdem serve`."""
    port = free_port()
    env = {
        **installed["env"],
        "LBDEM_REDIS_URL": ENV["LBDEM_REDIS_URL"].replace("/0", "/6"),
        "LBDEM_DATA_DIR": str(installed["root"] / "data"),
        "LBDEM_QUEUE": "installed",
    }
    # The documented way (service/README.md): lbdem serve, with Redis given (LBDEM_REDIS_URL).
    cmd = ["lbdem", "serve", "--port", str(port), "--worker-name", "installed@lbdem"]
    log = open(installed["root"] / "serve.log", "wb")  # noqa: SIM115
    procs = [
        subprocess.Popen(
            [str(installed["bin"] / cmd[0]), *cmd[1:]],
            cwd=installed["work"],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
    ]
    url = f"http://127.0.0.1:{port}"

    def healthy() -> bool:
        try:
            return httpx.get(f"{url}/health", timeout=2).status_code == 200
        except httpx.HTTPError:
            return False

    try:
        wait_until(healthy, 90, interval=0.3, what="the installed service healthy")
        yield url
    finally:
        for proc in procs:
            os.killpg(proc.pid, 15)
        for proc in procs:
            proc.wait(timeout=30)


def test_served_page_health_and_shipped_cases(served: str) -> None:
    health = httpx.get(f"{served}/health", timeout=10).json()
    assert health["solver"] == {"ok": True, "path": str(SOLVER.resolve())}
    assert health["workers"]["names"] == ["installed@lbdem"]
    page = httpx.get(f"{served}/ui/", timeout=10)
    assert page.status_code == 200 and "/ui/static/app.js" in page.text
    assert httpx.get(f"{served}/ui/static/app.js", timeout=10).status_code == 200
    shipped = sorted(  # every case file; the study files are studies, not cases
        p.relative_to(REPO / "cases").with_suffix("").as_posix()
        for p in (REPO / "cases").rglob("*.yaml")
        if p.relative_to(REPO / "cases").parts[0] != "studies"
    )
    listed = httpx.get(f"{served}/cases", timeout=10).json()["data"]
    assert sorted(c["name"] for c in listed) == shipped
    demo = httpx.get(f"{served}/cases/demo", timeout=10).json()
    assert demo["yaml"] == (REPO / "cases" / "demo.yaml").read_text()


def test_a_job_end_to_end(installed: dict[str, Any], served: str) -> None:
    case = installed["work"] / "box.yaml"
    import yaml

    case.write_text(yaml.safe_dump(BOX))
    r = run(installed, "lbdem", "submit", str(case), "--wait", "--poll", "0.2", "--url", served)
    assert r.returncode == 0, r.stderr
    job_id = r.stdout.strip()
    r = run(installed, "lbdem", "status", job_id, "--json", "--url", served)
    assert r.returncode == 0 and '"status": "completed"' in r.stdout
    body = httpx.get(f"{served}/jobs/{job_id}/series", timeout=10).json()
    series = body["series"]
    assert series["step"] == list(range(10, STEPS + 1, 10))
    for t, u in zip(series["time"], series["mean_velocity"], strict=True):
        assert u == pytest.approx(G * t / RHO, rel=1e-9)
