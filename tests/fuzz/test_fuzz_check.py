"""Mutated cases through `lbdem CASE -check`: exit 0 with a valid report that says ok, or exit 2
with a report that says why not, never anything else; and a case -check accepts starts (its
first steps run, or a run-time guard stops it: never exit 1, and no refusal after all but the
one -check cannot foresee, a random packing that does not converge)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

from hypothesis import HealthCheck, given, seed, settings

from case_mutations import (
    EXAMPLES,
    SEED,
    case_yaml,
    check_problems,
    mutated_case,
    replay_hint,
    strict_json,
)

REPO = Path(__file__).resolve().parents[2]
SOLVER = REPO / "solver" / "build" / "lbdem"
ENV = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}
#: Accepted cases are started when their -check memory estimate is below this.
START_MEMORY = 2.0e9
#: Seconds a started run is given: a dense random packing may take minutes, and a run still
#: going then has started.
START_TIMEOUT = 30.0
#: Exit codes of a run that started: finished, stopped by a guard (unstable), stopped by a limit.
STARTED = (0, 3, 4)
PACKING_REFUSAL = "the random packing did not converge"


def run(args: list[str], cwd: Path, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(SOLVER), *args],
        cwd=cwd,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@seed(SEED)
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(mutated_case())
def test_check_refuses_with_a_reason_or_accepts_a_case_that_starts(tmp_path_factory, drawn):
    base, changes, case = drawn
    folder = tmp_path_factory.mktemp("fuzz")
    path = folder / "case.yaml"
    path.write_text(case_yaml(case))
    check = run([str(path), "-check"], folder, timeout=60)
    problems = check_problems(check.returncode, check.stdout, check.stderr)
    assert not problems, f"{base} {changes}: {problems}; {replay_hint()}"
    if check.returncode:
        return
    report = json.loads(check.stdout)
    if report["memory_bytes"] > START_MEMORY:
        return
    # Two steps and the first of everything: placement or packing, the result file, row 0.
    try:
        start = run([str(path), "-run_steps", "2", "-output", "fuzz.h5"], folder, START_TIMEOUT)
    except subprocess.TimeoutExpired:
        return  # still running (a dense packing): it started
    tail = (start.stderr or start.stdout)[-1500:]
    if start.returncode == 2 and PACKING_REFUSAL in start.stderr:
        # Whether FIRE removes the overlaps of a random packing is known only by running it
        # (seconds at phi 0.55, minutes near phi_rcp), so -check cannot promise it: the run
        # refuses at start, as -check would (exit 2, one line, nothing written).
        assert not (folder / "fuzz.h5").exists(), f"{base} {changes}: a refused packing wrote"
        return
    assert start.returncode in STARTED, (
        f"{base} {changes}: -check said ok, the run exited {start.returncode}: {tail}; "
        f"{replay_hint()}"
    )
    for line in start.stdout.splitlines():  # every event a JSON object, whatever the strings
        try:
            event = strict_json(line)
        except ValueError as exc:
            raise AssertionError(
                f"{base} {changes}: a stdout line is not JSON ({exc}): {line[:300]!r}; "
                f"{replay_hint()}"
            ) from exc
        assert isinstance(event, dict) and "event" in event, f"{base} {changes}: {line[:300]!r}"
