"""Fuzz tests: the seed and the number of cases come from the environment (case_mutations.py),
so that `make fuzz` runs many more from a random seed and a failure replays from the seed."""

from __future__ import annotations

from case_mutations import EXAMPLES, SEED


def pytest_report_header() -> str:
    return f"fuzz: LBDEM_FUZZ_SEED={SEED} LBDEM_FUZZ_EXAMPLES={EXAMPLES}"
