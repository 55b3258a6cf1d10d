"""The ``lbdem`` command: run, submit, status, fetch, cancel, resume, plot, compare."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import httpx

from .schema import TERMINAL, CaseError, read_case_file

#: Exit codes of ``submit --wait`` and ``run``, after the solver's (DESIGN.md 6).
STATUS_EXIT = {"completed": 0, "failed": 1, "unstable": 3, "stopped": 4, "cancelled": 4}


class ProgressBar:
    """A one-line progress bar on a terminal (plain lines when not a terminal)."""

    def __init__(self, stream: TextIO = sys.stderr, width: int = 30) -> None:
        self.stream, self.width = stream, width
        self.tty = stream.isatty()
        self._last_plain = -1.0

    def update(self, step: int, steps: int, l_over_w: float | None, eta: float | None) -> None:
        fraction = min(1.0, step / steps) if steps else 0.0
        filled = int(fraction * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        text = f"[{bar}] {100 * fraction:5.1f}% step {step}/{steps}"
        if l_over_w is not None:
            text += f"  L/W {l_over_w:.4g}"
        if eta is not None:
            text += f"  ETA {eta:.0f} s"
        if self.tty:
            self.stream.write("\r" + text)
        elif fraction - self._last_plain >= 0.1 or fraction >= 1.0:
            self.stream.write(text + "\n")
            self._last_plain = fraction
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _fail(message: str, code: int = 1) -> int:
    sys.stderr.write(f"lbdem: error: {message}\n")
    return code


# Local runs.


def cmd_run(args: argparse.Namespace) -> int:
    """Run a case here with mpirun, with a progress bar; exits with the solver's code."""
    from .config import settings
    from .solver import Run, eta_seconds, run_command

    case_path = Path(args.case).resolve()
    try:
        read_case_file(case_path.read_text())
    except (CaseError, OSError) as exc:
        return _fail(f"{args.case}: {exc}", 2)
    output = Path(args.output).resolve() if args.output else None
    cmd = run_command(settings, args.ranks, case_path, output or "result.h5")
    if output is None:
        cmd = cmd[: cmd.index("-output")]
    log_path = Path(args.log).resolve() if args.log else Path(os.devnull)
    run = Run(cmd, cwd=Path.cwd(), log_path=log_path, echo=sys.stderr)
    try:
        run.start()
    except OSError as exc:
        return _fail(f"could not start {cmd[0]}: {exc}")
    bar = ProgressBar()
    end: dict[str, Any] = {}
    try:
        for event in run.events():
            if event["event"] == "progress":
                step, steps = event.get("step", 0), event.get("steps", 0)
                eta = eta_seconds(step, steps, event.get("wall"))
                bar.update(step, steps, event.get("L_over_W"), eta)
            elif event["event"] == "end":
                end = event
    except KeyboardInterrupt:
        run.stop(10.0)
    bar.close()
    code = run.wait()
    if end:
        sys.stderr.write(f"{end.get('status')}: {end.get('message', '')}\n")
    return code if code >= 0 else 1


# The service client.


class Client:
    """A thin client of the job API."""

    def __init__(self, url: str, api_key: str | None, timeout: float = 60.0) -> None:
        headers = {"X-API-Key": api_key} if api_key else {}
        self.http = httpx.Client(base_url=url.rstrip("/"), headers=headers, timeout=timeout)

    def request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        response = self.http.request(method, path, **kwargs)
        if response.status_code >= 400:
            raise ApiError(response)
        return response


class ApiError(Exception):
    def __init__(self, response: httpx.Response) -> None:
        try:
            detail: Any = response.json().get("detail", response.text)
        except ValueError:
            detail = response.text
        if isinstance(detail, list):
            detail = "\n  ".join(
                f"{'.'.join(map(str, d.get('loc', [])))}: {d.get('msg')}" for d in detail
            )
        super().__init__(f"HTTP {response.status_code}: {detail}")


def _client(args: argparse.Namespace) -> Client:
    return Client(args.url, args.api_key)


def wait_for(client: Client, job_id: str, poll: float = 1.0) -> dict[str, Any]:
    """Poll a job to its end, with a progress bar."""
    bar = ProgressBar()
    try:
        while True:
            job: dict[str, Any] = client.request("GET", f"/jobs/{job_id}").json()
            p = job.get("progress", {})
            if job["status"] == "running" or job["status"] in TERMINAL:
                bar.update(
                    p.get("step", 0), p.get("steps", 0), p.get("L_over_W"), p.get("eta_seconds")
                )
            if job["status"] in TERMINAL:
                return job
            time.sleep(poll)
    finally:
        bar.close()


def cmd_submit(args: argparse.Namespace) -> int:
    """Submit a case file; with --wait, follow it to its end."""
    try:
        text = Path(args.case).read_text()
    except OSError as exc:
        return _fail(str(exc), 2)
    client = _client(args)
    try:
        job = client.request("POST", "/jobs", json={"case_yaml": text, "ranks": args.ranks}).json()
        print(job["id"])
        if not args.wait:
            return 0
        job = wait_for(client, job["id"], args.poll)
    except ApiError as exc:
        return _fail(str(exc), 2)
    except httpx.HTTPError as exc:
        return _fail(f"cannot reach {args.url}: {exc}")
    sys.stderr.write(f"{job['status']}: {job.get('message', '')}\n")
    return STATUS_EXIT.get(job["status"], 1)


def cmd_status(args: argparse.Namespace) -> int:
    """One job's record as JSON, or a table of jobs."""
    client = _client(args)
    try:
        if args.job:
            print(json.dumps(client.request("GET", f"/jobs/{args.job}").json(), indent=2))
            return 0
        params = {"status": args.status} if args.status else {}
        jobs = client.request("GET", "/jobs", params=params).json()
    except ApiError as exc:
        return _fail(str(exc))
    except httpx.HTTPError as exc:
        return _fail(f"cannot reach {args.url}: {exc}")
    print(f"{'id':32}  {'status':9}  {'progress':>8}  name")
    for job in jobs["data"]:
        fraction = job.get("progress", {}).get("fraction", 0.0)
        print(f"{job['id']:32}  {job['status']:9}  {100 * fraction:7.1f}%  {job['name']}")
    return 0


def cmd_fetch(args: argparse.Namespace) -> int:
    """Download a job's result file."""
    client = _client(args)
    try:
        with client.http.stream("GET", f"/jobs/{args.job}/result") as response:
            if response.status_code >= 400:
                response.read()
                raise ApiError(response)
            out = Path(args.output or f"{args.job}.h5")
            tmp = out.with_name(out.name + ".part")
            with open(tmp, "wb") as f:
                for chunk in response.iter_bytes():
                    f.write(chunk)
            tmp.replace(out)
    except ApiError as exc:
        return _fail(str(exc))
    except httpx.HTTPError as exc:
        return _fail(f"cannot reach {args.url}: {exc}")
    print(out)
    return 0


def cmd_cancel(args: argparse.Namespace) -> int:
    """Cancel a queued or running job, or remove one that has ended."""
    try:
        response = _client(args).request("DELETE", f"/jobs/{args.job}")
    except ApiError as exc:
        return _fail(str(exc))
    except httpx.HTTPError as exc:
        return _fail(f"cannot reach {args.url}: {exc}")
    print("removed" if response.status_code == 204 else response.json()["status"])
    return 0


def cmd_resume(args: argparse.Namespace) -> int:
    """Queue a stopped job again from its checkpoint; with --wait, follow it to its end."""
    client = _client(args)
    try:
        job = client.request("POST", f"/jobs/{args.job}/resume").json()
        print(job["status"])
        if not args.wait:
            return 0
        job = wait_for(client, args.job, args.poll)
    except ApiError as exc:
        return _fail(str(exc))
    except httpx.HTTPError as exc:
        return _fail(f"cannot reach {args.url}: {exc}")
    sys.stderr.write(f"{job['status']}: {job.get('message', '')}\n")
    return STATUS_EXIT.get(job["status"], 1)


# Results.


def cmd_plot(args: argparse.Namespace) -> int:
    """Write one PNG per view of a result file: the given kinds, or every view it has data for.

    A view the file lacks data for is skipped with a one-line note, or is an error (exit 2)
    when it was asked for with --kind.
    """
    from .plots import DEFAULT, Options, PlotUnavailable, figure, png
    from .results import read_result

    kinds = [k.strip() for kind in args.kind or [] for k in kind.split(",") if k.strip()]
    kinds = kinds or list(DEFAULT)
    out = Path(args.output) if args.output else Path.cwd()
    single = out.suffix.lower() == ".png"
    if single and len(kinds) > 1:
        return _fail(f"--out {out}: a folder, for more than one plot", 2)
    try:
        if not single:
            out.mkdir(parents=True, exist_ok=True)
        result = read_result(args.result)
    except (OSError, ValueError) as exc:
        return _fail(f"{args.result}: {exc}", 2)
    options = Options(width=args.bin_width, at=args.at, step=args.step)
    written = 0
    for kind in kinds:
        target = out if single else out / f"{Path(args.result).stem}-{kind}.png"
        try:
            target.write_bytes(png(figure(result, kind, options)))
        except PlotUnavailable as exc:
            if args.kind:
                return _fail(f"{kind}: {exc}", 2)
            sys.stderr.write(f"lbdem: skipped {kind}: {exc}\n")
            continue
        except (ValueError, OSError) as exc:
            return _fail(f"{kind}: {exc}", 2)
        print(target)
        written += 1
    return 0 if written else _fail(f"{args.result}: nothing to plot")


def cmd_compare(args: argparse.Namespace) -> int:
    """Exit 0 when the series and profiles of two results agree, else 1 with a table."""
    from .results import compare_results

    try:
        diffs = compare_results(
            args.a, args.b, rtol=args.rtol, atol=args.atol, skip=set(args.skip), scaled=args.scaled
        )
    except OSError as exc:
        return _fail(str(exc), 2)
    if not diffs:
        print(f"agree (rtol={args.rtol:g}, atol={args.atol:g})")
        return 0

    def num(v: float | int | None) -> str:
        return "" if v is None else f"{v:.3g}"

    print(f"{'dataset':28}  {'max abs':>10}  {'max rel':>10}  {'first row':>9}  reason")
    for d in diffs:
        print(
            f"{d.name:28}  {num(d.max_abs):>10}  {num(d.max_rel):>10}  "
            f"{num(d.first_row):>9}  {d.reason}"
        )
    return 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lbdem", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def service(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--url",
            default=os.environ.get("LBDEM_URL", "http://127.0.0.1:8000"),
            help="the service (default: $LBDEM_URL or http://127.0.0.1:8000)",
        )
        p.add_argument(
            "--api-key",
            default=os.environ.get("LBDEM_API_KEY"),
            help="API key (default: $LBDEM_API_KEY)",
        )

    p = sub.add_parser("run", help="run a case here with mpirun")
    p.add_argument("case")
    p.add_argument("--ranks", "-n", type=int, default=1)
    p.add_argument("--output", "-o", help="result file (default: the case's output.file)")
    p.add_argument("--log", help="also write the solver's output to this file")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("submit", help="submit a case to the service")
    p.add_argument("case")
    p.add_argument("--ranks", "-n", type=int, default=1)
    p.add_argument("--wait", action="store_true", help="follow the job to its end")
    p.add_argument("--poll", type=float, default=1.0, help="seconds between polls")
    service(p)
    p.set_defaults(func=cmd_submit)

    p = sub.add_parser("status", help="a job's record, or the list of jobs")
    p.add_argument("job", nargs="?")
    p.add_argument("--status", help="list only jobs in this state")
    service(p)
    p.set_defaults(func=cmd_status)

    p = sub.add_parser("fetch", help="download a job's result file")
    p.add_argument("job")
    p.add_argument("--output", "-o")
    service(p)
    p.set_defaults(func=cmd_fetch)

    p = sub.add_parser("cancel", help="cancel a job, or remove one that has ended")
    p.add_argument("job")
    service(p)
    p.set_defaults(func=cmd_cancel)

    p = sub.add_parser("resume", help="queue a stopped job again from its checkpoint")
    p.add_argument("job")
    p.add_argument("--wait", action="store_true", help="follow the job to its end")
    p.add_argument("--poll", type=float, default=1.0, help="seconds between polls")
    service(p)
    p.set_defaults(func=cmd_resume)

    p = sub.add_parser("plot", help="plot the paper's views of a result file to PNG")
    p.add_argument("result")
    p.add_argument(
        "--kind",
        action="append",
        help="dispersion, size_bins, bins_over_length, segregation, velocity_profile, "
        "concentration_profile, or a series name; repeatable or comma-separated "
        "(default: every view the file has data for)",
    )
    p.add_argument(
        "--bin-width",
        type=float,
        default=0.4e-6,
        help="radius bin width in m (default 0.4e-6, the paper's)",
    )
    row = p.add_mutually_exclusive_group()
    row.add_argument("--at", type=float, help="size bins and profiles at the row nearest this L/W")
    row.add_argument("--step", type=int, help="size bins and profiles at this step")
    p.add_argument(
        "--output", "--out", "-o", help="a folder (made if missing), or a .png for one view"
    )
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("compare", help="compare the series and profiles of two results")
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--rtol", type=float, default=0.0)
    p.add_argument("--atol", type=float, default=0.0)
    p.add_argument(
        "--skip", action="append", default=[], help="a dataset to leave out (repeatable)"
    )
    p.add_argument(
        "--scaled", action="store_true", help="atol grows by rtol times each dataset's magnitude"
    )
    p.set_defaults(func=cmd_compare)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    code: int = args.func(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
