"""The solver's parts keep to their layers (DESIGN.md 3, issue 25): the physics parts take their
own parameters and never include the case; the exact sums' 128-bit split and the HDF5 call
check are written once; the step loop stays the size of its anchor, LAMMPS's Verlet::run."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from conftest import REPO

SRC = REPO / "solver" / "src"
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.MULTILINE)


def included(path: Path) -> set[Path]:
    """The project headers a file includes, as paths resolved from its folder."""
    return {(path.parent / name).resolve() for name in INCLUDE.findall(path.read_text())}


def sources(*folders: str) -> list[Path]:
    return sorted(p for folder in folders for p in (SRC / folder).glob("*.[ch]"))


@pytest.mark.parametrize("folder", ["fluid", "particles", "coupling"])
def test_the_physics_parts_never_include_the_case(folder):
    case_h = (SRC / "case" / "case.h").resolve()
    files = sources(folder)
    assert files, folder
    offenders = [p.relative_to(SRC).as_posix() for p in files if case_h in included(p)]
    assert offenders == []


def test_the_diagnostics_take_their_own_parameters():
    case_h = (SRC / "case" / "case.h").resolve()
    for name in ("diagnostics.h", "diagnostics.c"):
        assert case_h not in included(SRC / "results" / name), name


def files_matching(pattern: str) -> list[str]:
    return sorted(
        p.relative_to(SRC).as_posix()
        for p in SRC.rglob("*.[ch]")
        if re.search(pattern, p.read_text())
    )


def test_the_exact_split_and_the_hdf5_check_are_written_once():
    assert files_matching(r">>\s*(64|42|84)\b") == ["exactint.h"]  # the 128-bit halves and pieces
    assert files_matching(r"#\s*define\s+HCALL\b") == ["results/hcall.h"]


def function_lengths(path: Path) -> dict[str, int]:
    """Lines of each function of a C file: from the line that names it to its closing brace,
    both at column 0 (the layout every file of solver/src keeps)."""
    lengths: dict[str, int] = {}
    head = name = start = None
    for i, line in enumerate(path.read_text().splitlines()):
        if re.match(r"[A-Za-z_].*\(", line) and not line.rstrip().endswith(";"):
            bare = re.sub(r"__attribute__\s*\(\(.*?\)\)", "", line)  # always_inline kernels
            head = (i, re.search(r"(\w+)\s*\(", bare).group(1))
        elif line.startswith("{") and head is not None:
            (start, name), head = head, None
        elif line.startswith("}") and start is not None:
            lengths[name] = i - start + 1
            start = None
    return lengths


def test_the_run_loop_is_the_size_of_its_anchor():
    lengths = function_lengths(SRC / "run.c")
    assert 20 < lengths["Run"] < 60, lengths["Run"]
    assert max(lengths.values()) <= 80, lengths


def test_no_function_of_the_solver_over_80_lines():
    """Issue 25's bound for every part, not the loop alone: the kernel's window, the neighbour
    lists, the borders, the packing and the scene's build were split by phase to meet it."""
    lengths = {
        f"{path.relative_to(SRC).as_posix()}:{name}": n
        for path in sorted(SRC.rglob("*.c"))
        for name, n in function_lengths(path).items()
    }
    assert len(lengths) > 200  # every file's functions were found
    assert {k: n for k, n in lengths.items() if n > 80} == {}
