"""The ``lbdem`` command: run, submit, status, fetch, cancel, resume, plot, compare."""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn, TextIO

import httpx
from tqdm import tqdm

from . import __version__
from .schema import TERMINAL, CaseError, read_case_file
from .solver import EXIT_COMPLETED, EXIT_ERROR, EXIT_REFUSED, EXIT_STOPPED, EXIT_UNSTABLE

#: A job cancelled through the service (the solver has no such end: it is stopped by a signal).
EXIT_CANCELLED = 5
#: The exit code of every command, by job state where a command follows a job to its end
#: (``submit --wait``, ``resume --wait``); ``run`` exits with the solver's own code.
STATUS_EXIT = {
    "completed": EXIT_COMPLETED,
    "failed": EXIT_ERROR,
    "unstable": EXIT_UNSTABLE,
    "stopped": EXIT_STOPPED,
    "cancelled": EXIT_CANCELLED,
}
EXIT_CODES = f"""\
exit codes (every command; 0 to 4 are the solver's own, DESIGN.md 6):
  {EXIT_COMPLETED}  done: the run or job completed; compare: the results agree
  {EXIT_ERROR}  failed: the run or job failed, the service could not be reached or answered
     5xx, the solver could not start; compare: the results differ
  {EXIT_REFUSED}  refused: bad command line, a case the schema, the service's limits or the
     solver's -check refuse (nothing ran), a request the service refused (HTTP 4xx), a file
     that cannot be read
  {EXIT_UNSTABLE}  unstable: the run stopped on a NaN, Mach > 1 or an overlap (rows so far kept)
  {EXIT_STOPPED}  stopped: by a signal (Ctrl-C) or a wall-time limit, checkpoint written;
     resumable (lbdem resume, or lbdem run -restart CHECKPOINT)
  {EXIT_CANCELLED}  cancelled: the job was cancelled through the service (lbdem cancel)
"""


#: How each stop rule's measure reads (the solver's progress lines, DESIGN.md 6).
RULE_LABEL = {"steps": "step {reached:.0f}/{asked:.0f}", "time": "t {reached:.4g}/{asked:.4g} s",
              "L_over_W": "L/W {reached:.4g}/{asked:.4g}"}  # fmt: skip


def describe_progress(p: dict[str, Any]) -> tuple[float, str]:
    """(fraction, text) of a progress line or a job record's progress: the stop rule's measure
    (L/W reached over L/W asked for a length rule, steps only for a steps rule)."""
    rule = p.get("rule") or "steps"
    reached = p.get("reached", p.get("step", 0)) or 0
    asked = p.get("asked", p.get("steps", 0)) or 0
    fraction = p.get("fraction")
    if fraction is None:
        fraction = min(1.0, reached / asked) if asked else 0.0
    text = RULE_LABEL.get(rule, RULE_LABEL["steps"]).format(reached=reached, asked=asked)
    left = p.get("seconds_left", p.get("eta_seconds"))
    if left is not None and fraction < 1.0:
        text += f", {left:.0f} s left"
    return float(fraction), text


class ProgressBar:
    """tqdm's bar on a terminal, in the unit the run stops on, with the solver's time left at
    its recent pace; a plain line each tenth of the way when not a terminal."""

    def __init__(self, stream: TextIO = sys.stderr) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self._bar: tqdm[NoReturn] | None = None  # a bar over no iterable (set by hand)
        self._last_plain = -1.0

    def update(self, progress: dict[str, Any]) -> None:
        fraction, text = describe_progress(progress)
        if self.tty:
            if self._bar is None:
                self._bar = tqdm(total=1.0, file=self.stream, bar_format="{l_bar}{bar}| {postfix}")
            self._bar.n = fraction
            self._bar.set_postfix_str(text, refresh=True)
        elif fraction - self._last_plain >= 0.1 or (fraction >= 1.0 > self._last_plain):
            self.stream.write(f"{100 * fraction:5.1f}% {text}\n")
            self.stream.flush()
            self._last_plain = fraction

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _fail(message: str, code: int = EXIT_ERROR) -> int:
    sys.stderr.write(f"lbdem: error: {message}\n")
    return code


def _refused(exc: ApiError) -> int:
    """A request the service answered with an error: 2 for 4xx (refused), else 1."""
    return _fail(str(exc), EXIT_REFUSED if 400 <= exc.status < 500 else EXIT_ERROR)


def solver_version(timeout: float = 60.0) -> str:
    """The solver's version and commit from its ``-version`` line (the provenance it writes into
    every result, solver/RESULT.md); or why it is not known."""
    import subprocess

    from .config import settings
    from .solver import parse_event, solver_env, solver_path

    binary = solver_path(settings)
    if not os.access(binary, os.X_OK):
        return f"not found at {binary} (set LBDEM_SOLVER, or put lbdem-solver on the PATH)"
    try:
        proc = subprocess.run(
            [str(binary), "-version"],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=solver_env(),
            stdin=subprocess.DEVNULL,
            check=False,
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return f"unknown: {binary} did not run ({exc})"
    for line in proc.stdout.splitlines():  # after PETSc's banner
        event = parse_event(line)
        if event and event["event"] == "version":
            return f"{event['solver_version']} (commit {event['git_commit']}, {binary})"
    tail = (proc.stderr or proc.stdout).strip()[-300:]
    return f"unknown: {binary} printed no version line (exit {proc.returncode}: {tail})"


class _Version(argparse.Action):
    """``--version``: the package's version and the solver's (found as the service finds it)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help=kwargs.get("help"))

    def __call__(self, parser: argparse.ArgumentParser, *_: Any) -> None:
        print(f"lbdem {__version__}")
        print(f"solver {solver_version()}")
        parser.exit(EXIT_COMPLETED)


#: A solver option on the command line of ``lbdem run`` (DESIGN.md 6): a single dash and a
#: lower-case key of two letters or more, as ``-restart`` or ``-run_steps`` (``section.key``
#: with ``_`` for ``.``); its value is the next word unless that is another option.
_SOLVER_OPTION = re.compile(r"^-[a-z]{2}[a-z0-9_]*$")
_NUMBER = re.compile(r"^-?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def split_solver_options(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """The words of ``lbdem run ...`` for argparse, and the solver's options (-KEY [VALUE])."""
    ours: list[str] = []
    solver: list[str] = []
    i = 0
    while i < len(argv):
        word = argv[i]
        if word == "--":
            ours += argv[i:]
            break
        if _SOLVER_OPTION.match(word):
            solver.append(word)
            nxt = argv[i + 1] if i + 1 < len(argv) else None
            if nxt is not None and (not nxt.startswith("-") or _NUMBER.match(nxt)):
                solver.append(nxt)
                i += 1
        else:
            ours.append(word)
        i += 1
    return ours, solver


# Local runs.


def cmd_run(args: argparse.Namespace) -> int:
    """Run a case here with mpirun, with a progress bar; exits with the solver's code."""
    from .config import settings
    from .solver import Run, run_command

    case_path = Path(args.case).resolve()
    try:
        read_case_file(case_path.read_text())
    except (CaseError, OSError) as exc:
        return _fail(f"{args.case}: {exc}", 2)
    options = list(args.solver_options)
    output_arg, restart_arg = args.output, None
    for flag in ("-output", "-restart"):  # the solver's spellings of --output and -restart
        while flag in options:
            at = options.index(flag)
            if at + 1 >= len(options) or options[at + 1].startswith("-"):
                return _fail(f"{flag} needs a file name", EXIT_REFUSED)
            value = options[at + 1]
            del options[at : at + 2]
            if flag == "-output":
                output_arg = value
            else:
                restart_arg = value
    restart = Path(restart_arg).resolve() if restart_arg else None
    if restart is not None and not restart.is_file():
        return _fail(f"-restart {restart_arg}: no such checkpoint file", EXIT_REFUSED)
    output = Path(output_arg).resolve() if output_arg else None
    cmd = run_command(settings, args.ranks, case_path, output or "result.h5", restart)
    if output is None:
        at = cmd.index("-output")
        del cmd[at : at + 2]
    cmd += options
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
                bar.update(event)
            elif event["event"] == "end":
                end = event
    except KeyboardInterrupt:
        run.stop(10.0)
    bar.close()
    code = run.wait()
    if end:
        sys.stderr.write(f"{end.get('status')}: {end.get('message', '')}\n")
    return code if code >= 0 else 1


def cmd_serve(args: argparse.Namespace) -> int:
    """Redis, the API and a worker here (lbdem.serve)."""
    from .serve import serve

    try:
        return serve(args.host, args.port, args.redis_port, args.concurrency, args.worker_name)
    except (OSError, RuntimeError) as exc:
        return _fail(str(exc))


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
        self.status = response.status_code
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
                bar.update(p)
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
        return _fail(str(exc), EXIT_REFUSED)
    client = _client(args)
    try:
        job = client.request("POST", "/jobs", json={"case_yaml": text, "ranks": args.ranks}).json()
        print(job["id"])
        if not args.wait:
            return 0
        job = wait_for(client, job["id"], args.poll)
    except ApiError as exc:
        return _refused(exc)
    except httpx.HTTPError as exc:
        return _fail(f"cannot reach {args.url}: {exc}")
    sys.stderr.write(f"{job['status']}: {job.get('message', '')}\n")
    return STATUS_EXIT.get(job["status"], 1)


def cmd_status(args: argparse.Namespace) -> int:
    """A table of jobs, or one job's summary; with --json, the API's records as they are."""
    client = _client(args)
    try:
        if args.job:
            body = client.request("GET", f"/jobs/{args.job}").json()
        else:
            params = {"status": args.status} if args.status else {}
            body = client.request("GET", "/jobs", params=params).json()
    except ApiError as exc:
        return _refused(exc)
    except httpx.HTTPError as exc:
        return _fail(f"cannot reach {args.url}: {exc}")
    if args.json:
        print(json.dumps(body, indent=2))
    elif args.job:
        progress = body.get("progress", {})
        print(f"{body['id']}  {body['status']}  {100 * progress.get('fraction', 0.0):.1f}%")
        print(f"name: {body['name']}")
        print(f"message: {body.get('message', '')}")
        for key in ("created_at", "started_at", "finished_at", "exit_code"):
            if body.get(key) is not None:
                print(f"{key}: {body[key]}")
    else:
        print(f"{'id':32}  {'status':9}  {'progress':>8}  name")
        for job in body["data"]:
            fraction = job.get("progress", {}).get("fraction", 0.0)
            print(f"{job['id']:32}  {job['status']:9}  {100 * fraction:7.1f}%  {job['name']}")
    return EXIT_COMPLETED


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
        return _refused(exc)
    except httpx.HTTPError as exc:
        return _fail(f"cannot reach {args.url}: {exc}")
    print(out)
    return 0


def cmd_cancel(args: argparse.Namespace) -> int:
    """Cancel a queued or running job, or remove one that has ended."""
    try:
        response = _client(args).request("DELETE", f"/jobs/{args.job}")
    except ApiError as exc:
        return _refused(exc)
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
        return _refused(exc)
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
    from .study_plots import STUDY_VIEWS, is_study, study_figure

    kinds = [k.strip() for kind in args.kind or [] for k in kind.split(",") if k.strip()]
    study = is_study(args.result)
    kinds = kinds or list(STUDY_VIEWS if study else DEFAULT)
    out = Path(args.output) if args.output else Path.cwd()
    single = out.suffix.lower() == ".png"
    if single and len(kinds) > 1:
        return _fail(f"--out {out}: a folder, for more than one plot", 2)
    try:
        if not single:
            out.mkdir(parents=True, exist_ok=True)
        result = None if study else read_result(args.result)
    except (OSError, ValueError) as exc:
        return _fail(f"{args.result}: {exc}", 2)
    options = Options(width=args.bin_width, at=args.at, step=args.step)
    written = 0
    for kind in kinds:
        target = out if single else out / f"{Path(args.result).stem}-{kind}.png"
        try:
            if study:
                drawn = study_figure(args.result, kind)
            else:
                drawn = figure(result or args.result, kind, options)
            target.write_bytes(png(drawn))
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
    parser = argparse.ArgumentParser(
        prog="lbdem",
        description=__doc__,
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--version", action=_Version, help="the package's version and the solver's, and exit"
    )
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

    p = sub.add_parser(
        "run",
        help="run a case here with mpirun",
        usage="lbdem run CASE [--ranks N] [--output FILE] [--log FILE] "
        "[-restart CHECKPOINT] [-KEY VALUE ...]",
        description="Run a case here with mpirun and the solver, with a progress bar. The "
        "solver's own options pass through as it takes them: -restart CHECKPOINT goes on "
        "from a checkpoint (in the same result file), -KEY VALUE overrides a key of the case "
        "(section.key written section_key: -run_steps 1000, -particles_seed 2), -output FILE "
        "is --output. Exits with the solver's code.",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("case")
    p.add_argument("--ranks", "-n", type=int, default=1)
    p.add_argument("--output", "-o", help="result file (default: the case's output.file)")
    p.add_argument("--log", help="also write the solver's output to this file")
    p.set_defaults(func=cmd_run, solver_options=[])

    p = sub.add_parser(
        "serve",
        help="run the service here: Redis (unless LBDEM_REDIS_URL is set), the API, one worker",
        description="Redis (unless LBDEM_REDIS_URL is set; its data in $LBDEM_DATA_DIR/redis), "
        "the API and one worker of this installation, until Ctrl-C or SIGTERM. Every other "
        "setting is the environment's (LBDEM_*, service/README.md).",
    )
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--redis-port", type=int, default=6379, help="the Redis it starts")
    p.add_argument("--concurrency", type=int, default=1, help="jobs the worker runs at once")
    p.add_argument("--worker-name", default="worker@%h", help="the worker's Celery hostname")
    p.set_defaults(func=cmd_serve)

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
    p.add_argument("--json", action="store_true", help="the API's JSON (a record, or the list)")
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
    __import__("lbdem.study_cli").study_cli.add_study_parser(sub, service)  # lbdem study ...
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    solver_options: list[str] = []
    if words and words[0] == "run":
        words, solver_options = split_solver_options(words)
    args = build_parser().parse_args(words)
    if solver_options:
        args.solver_options = solver_options
    code: int = args.func(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
