"""The case schema (DESIGN.md 4a) as pydantic v2 models, and the job API's schema family.

The schema checks structure and types; the solver's ``-check`` decides the physics. Unknown
keys are errors everywhere, as in the solver. A case is written back for the solver with only
the keys the user set, so the solver's own defaults stay the one source of truth.
"""

from __future__ import annotations

import math
import re
from datetime import datetime
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PositiveFloat,
    PositiveInt,
    ValidationError,
    field_validator,
    model_validator,
)

NonNegativeFloat = Annotated[float, Field(ge=0)]
NonNegativeInt = Annotated[int, Field(ge=0)]
#: A plain file name: no folders, no leading dot, nothing a shell or a path would read.
FileName = Annotated[str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}$")]


def key(unit: str | None, meaning: str, default: Any = ..., **limits: Any) -> Any:
    """A case key as a pydantic Field: its meaning and unit (cases/README.md's tables) in the
    JSON schema, so that the OpenAPI document and /docs show them beside the key's limits.

    The unit is the description's last bracket and the ``x-unit`` keyword; ``None``: a key
    without a unit (a name, a choice, a switch); ``"1"``: dimensionless.
    """
    description = f"{meaning} [{unit}]" if unit else meaning
    extra: dict[str, Any] | None = {"x-unit": unit} if unit else None
    return Field(default, description=description, json_schema_extra=extra, **limits)


class _Strict(BaseModel):
    # inf and nan are refused where they are read (the solver refuses them too)
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Domain(_Strict):
    """The channel (required): periodic along x and z, walls across y."""

    length: PositiveFloat = key("m", "X, the flow direction, periodic; a multiple of lattice.dx")
    width: PositiveFloat = key("m", "W, across the channel (y), between the walls")
    depth: PositiveFloat = key("m", "Z, the neutral direction, periodic")


class Lattice(_Strict):
    dx: PositiveFloat = key("m", "lattice spacing")
    tau: PositiveFloat | None = key(
        "1", "BGK relaxation time (default 1.0); must exceed 0.5", default=None
    )


class FluidInitial(_Strict):
    type: Literal["rest", "shear_wave"] | None = key(
        None, "rest (default), or shear_wave (verification; needs walls.type none)", default=None
    )
    amplitude: float | None = key("m/s", "shear wave: U in u_x = U sin(2 pi k y / W)", None)
    wavenumber: PositiveInt | None = key("1", "shear wave: k (default 1)", default=None)


class Fluid(_Strict):
    density: PositiveFloat = key("kg/m^3", "fluid density")
    viscosity: PositiveFloat = key("m^2/s", "kinematic viscosity nu")
    pressure_gradient: float | None = key(
        "Pa/m", "G along +x, as a body-force density (default 0: no forcing)", default=None
    )
    initial: FluidInitial | None = None


class Walls(_Strict):
    type: Literal["rough", "smooth", "none"] | None = key(
        None,
        "smooth (default): bounce-back planes at y = 0, W; none: y periodic; rough: wall spheres",
        None,
    )
    sphere_radius: PositiveFloat | None = key(
        "m", "rough walls only: the wall spheres' radius (default: the smallest particle's)", None
    )

    @model_validator(mode="after")
    def _radius_only_for_rough(self) -> Walls:
        if self.sphere_radius is not None and self.type != "rough":
            raise ValueError(
                f"sphere_radius is only used by rough walls, not {self.type or 'smooth'}"
            )
        return self


class PsdWeibull(_Strict):
    type: Literal["weibull"]
    shape: PositiveFloat = key("1", "lambda_1 of (2.12)")
    scale: PositiveFloat = key("m", "lambda_2 of (2.12): the Weibull of a - min_radius")
    min_radius: PositiveFloat = key("m", "smallest species radius")
    max_radius: PositiveFloat = key("m", "largest species radius")
    radius_step: PositiveFloat = key("m", "spacing of the species radii")


class PsdSpecies(_Strict):
    type: Literal["species"]
    radius: list[PositiveFloat] = key(
        "m", "increasing radii, one per species", min_length=1, max_length=1000
    )
    number_fraction: list[NonNegativeFloat] | None = key(
        "1", "one per radius, summing to 1 (or volume_fraction)", None, max_length=1000
    )
    volume_fraction: list[NonNegativeFloat] | None = key(
        "1", "one per radius, summing to 1 (or number_fraction)", None, max_length=1000
    )

    @model_validator(mode="after")
    def _one_fraction(self) -> PsdSpecies:
        given = [f for f in (self.number_fraction, self.volume_fraction) if f is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of number_fraction and volume_fraction")
        if len(given[0]) != len(self.radius):
            raise ValueError(f"{len(self.radius)} radii but {len(given[0])} fractions")
        return self


class PsdBidisperse(_Strict):
    type: Literal["bidisperse"]
    small_radius: PositiveFloat = key("m", "a_S")
    large_radius: PositiveFloat = key("m", "a_L, above a_S")
    small_number_fraction: Annotated[float, Field(gt=0, lt=1)] = key("1", "N_S")


class PsdMoments(_Strict):
    type: Literal["moments"]
    moments: list[float] = key(
        "[m, m^2, 1]",
        "[M1, M2, M3]: the bidisperse distribution of these moments (3.5)",
        min_length=3,
        max_length=3,
    )


class PsdMonodisperse(_Strict):
    type: Literal["monodisperse"]
    radius: PositiveFloat = key("m", "the one radius")


Psd = Annotated[
    PsdWeibull | PsdSpecies | PsdBidisperse | PsdMoments | PsdMonodisperse,
    Field(discriminator="type"),
]


class Contact(_Strict):
    young_modulus: PositiveFloat | None = key("Pa", "E of every sphere and wall", None)
    poisson_ratio: Annotated[float, Field(gt=-1, lt=0.5)] | None = key(
        "1", "nu (default 0.3)", None
    )
    restitution: Annotated[float, Field(gt=0, le=1)] | None = key("1", "e (default 0.8)", None)
    friction: NonNegativeFloat | None = key("1", "Coulomb mu (default 0.5); 0: none", None)


class Particles(_Strict):
    """A size distribution and a volume fraction, or explicit ``positions``."""

    volume_fraction: Annotated[float, Field(gt=0, lt=1)] | None = key(
        "1", "bulk phi over X W Z (required without positions)", None
    )
    density: PositiveFloat | None = key("kg/m^3", "particle density rho_p", None)
    psd: Psd | None = None
    contact: Contact | None = None
    hydrodynamic_torque: bool | None = key(
        None, "suspensions: the fluid's torque turns the particles (default false)", None
    )
    hydrodynamic_radius: Literal["contact", "calibrated", "fitted"] | float | None = key(
        None,
        "suspensions: contact (default, the paper's), fitted (a + delta(tau, a/dx) dx^2/a, the "
        "drag within 2% from a/dx 5; unstable in dense rough-walled suspensions), calibrated "
        "(a + 1.07 dx^2/a, tau 1) or a number k (a + k dx^2/a)",
        None,
    )
    seed: NonNegativeInt | None = key("1", "seed of the random packing (default 1)", None)
    positions: list[float] | None = key(
        "m",
        "explicit particles: x, y, z, radius per particle, one flat list",
        None,
        max_length=4_000_000,
    )
    velocities: list[float] | None = key(
        "m/s",
        "with positions: vx, vy, vz per particle (default zero)",
        None,
        max_length=3_000_000,
    )
    fixed: bool | None = key(None, "hold every particle still (default false)", None)
    gravity: list[float] | None = key(
        "m/s^2",
        "body acceleration on the particles (default [0, 0, 0])",
        None,
        min_length=3,
        max_length=3,
    )
    packing_iterations: PositiveInt | None = key(
        "1", "FIRE iterations the packing may take (default 400000)", None
    )


class Dem(_Strict):
    substeps: PositiveInt | Literal["auto"] | None = key(
        "1", "DEM substeps per step (default 1); auto: the fewest under the DEM limit", None
    )
    dt: PositiveFloat | None = key("s", "the step of a dry scene (refused with a fluid)", None)
    check_exchange: bool | None = key(None, "self-check of the ghosts every step", None)
    skin: NonNegativeFloat | None = key(
        "m", "the Verlet lists' skin (default a_min / 10); 0: rebuilt every step", None
    )


class Run(_Strict):
    steps: PositiveInt | None = key("1", "stop after this many steps", None)
    length_over_width: PositiveFloat | None = key(
        "1", "stop at the first step where L/W (3.4) reaches this", None
    )
    time: PositiveFloat | None = key("s", "stop at the first step at or after this time", None)
    max_wall_time: PositiveFloat | None = key(
        "s", "then stop with status stopped (exit 4, checkpoint written)", None
    )

    @model_validator(mode="after")
    def _has_stop(self) -> Run:
        if self.steps is None and self.length_over_width is None and self.time is None:
            raise ValueError("give at least one of steps, length_over_width and time")
        return self


class Output(_Strict):
    file: FileName | None = key(None, "the result file (default result.h5)", None)
    series_interval: PositiveInt | None = key(
        "steps", "a row of /series every this many steps (default 100)", None
    )
    profile_interval: PositiveInt | None = key(
        "steps", "a row of /profiles every this many steps (default 1000)", None
    )
    profile_bins: PositiveInt | None = key(
        "1", "bins across y for the profiles (default min(50, nodes across))", None
    )
    snapshot_interval: NonNegativeInt | None = key(
        "steps", "snapshots of the fields every this many steps (default 0: none)", None
    )
    checkpoint_interval: NonNegativeInt | None = key(
        "steps", "a checkpoint every this many steps (default 0: only when stopped)", None
    )
    checkpoint_file: FileName | None = key(
        None, "the checkpoint file (default <file>.checkpoint.h5)", None
    )


class Stability(_Strict):
    max_mach: PositiveFloat | None = key(
        "1", "refuse an expected Mach number above this (default 0.3)", None
    )
    max_dem_dt_ratio: PositiveFloat | None = key(
        "1", "DEM time-step limit dt_DEM / dt_max (2.7) (default 0.5)", None
    )
    max_overlap: PositiveFloat | None = key(
        "1", "largest overlap of the smaller radius before unstable (default 0.1)", None
    )


class Case(_Strict):
    """One case file (DESIGN.md 4a), SI units."""

    name: str = key(
        None,
        "used in logs and progress lines",
        min_length=1,
        max_length=100,
        pattern=r"^[^\x00-\x1f\x7f]+$",
    )
    domain: Domain
    lattice: Lattice
    fluid: Fluid | None = None
    walls: Walls | None = None
    particles: Particles | None = None
    dem: Dem | None = None
    run: Run
    output: Output | None = None
    stability: Stability | None = None

    def nodes(self) -> float:
        """Lattice nodes the domain needs at this spacing (nx ny nz), as a real: inf where the
        count is beyond a double."""
        d, dx = self.domain, self.lattice.dx
        n = 1.0
        for length in (d.length, d.width, d.depth):
            spacings = length / dx
            n *= max(1.0, float(round(spacings))) if math.isfinite(spacings) else math.inf
        return n

    def to_yaml(self) -> str:
        """The case as YAML, with only the keys that were given."""
        return yaml.safe_dump(
            self.model_dump(mode="json", exclude_unset=True), sort_keys=False, width=1000
        )


def safe_name(name: str) -> str:
    """A name made safe for a file name: letters, digits, '-', '_', '.'; at most 64."""
    cleaned = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "case"
    return cleaned[:64]


class CaseError(ValueError):
    """A case that could not be read or validated; ``errors`` are FastAPI-style entries."""

    def __init__(self, errors: list[dict[str, Any]]) -> None:
        super().__init__("; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors))
        self.errors = errors


class _NoAliasLoader(yaml.SafeLoader):
    """Safe YAML without anchors and aliases (no expansion bombs)."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()  # type: ignore[no-untyped-call]
            raise yaml.composer.ComposerError(
                None, None, "aliases are not allowed in a case", event.start_mark
            )
        return super().compose_node(parent, index)


def load_yaml(text: str, loc: tuple[str | int, ...] = ("case_yaml",)) -> Any:
    """Parse YAML text safely; CaseError with the line and column on a syntax error."""
    try:
        return yaml.load(text, Loader=_NoAliasLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise CaseError(
            [{"loc": list(loc), "msg": f"invalid YAML{where}: {problem}", "type": "yaml_invalid"}]
        ) from exc


def validate_case(data: Any, loc: tuple[str | int, ...] = ("case",)) -> Case:
    """Validate a mapping as a Case; CaseError lists every bad field with its path."""
    if not isinstance(data, dict):
        raise CaseError(
            [{"loc": list(loc), "msg": "a case must be a mapping", "type": "mapping_type"}]
        )
    try:
        return Case.model_validate(data)
    except ValidationError as exc:
        raise CaseError(
            [
                {"loc": [*loc, *e["loc"]], "msg": e["msg"], "type": e["type"]}
                for e in exc.errors(include_url=False, include_context=False)
            ]
        ) from exc


def read_case_file(text: str) -> Case:
    """Read and validate the text of a case file."""
    return validate_case(load_yaml(text, loc=("case",)), loc=("case",))


# The job API's schema family.

JobStatus = Literal["queued", "running", "completed", "stopped", "failed", "unstable", "cancelled"]
#: States in which nothing runs: the job ended. A stopped job can be resumed (queued again).
TERMINAL: frozenset[str] = frozenset({"completed", "stopped", "failed", "unstable", "cancelled"})


class JobBase(BaseModel):
    model_config = ConfigDict(extra="forbid")

    ranks: int = Field(default=1, ge=1, le=1024)


class JobCreate(JobBase):
    """A submission: the case as a JSON mapping (``case``) or as YAML text (``case_yaml``)."""

    case: Case | None = None
    case_yaml: str | None = None

    @model_validator(mode="after")
    def _one_case(self) -> JobCreate:
        if (self.case is None) == (self.case_yaml is None):
            raise ValueError("give exactly one of case and case_yaml")
        return self


class Progress(BaseModel):
    """A job's progress in the unit its run stops on (the solver's progress lines)."""

    step: int = 0
    #: The steps asked, or for an L/W or time rule the check's estimate of them.
    steps: int = 0
    #: Of the case's stop rules, the one nearest its end: ``steps``, ``time`` or ``L_over_W``.
    rule: Literal["steps", "time", "L_over_W"] | None = None
    #: What the rule has reached and asks, in its unit (steps, s, L/W).
    reached: float | None = None
    asked: float | None = None
    L_over_W: float | None = None
    time: float | None = None
    wall: float | None = None
    mlups: float | None = None
    #: reached / asked.
    fraction: float = 0.0
    #: Seconds left at the pace of about the last 30 s (the solver's ``seconds_left``).
    eta_seconds: float | None = None


class Attempt(BaseModel):
    """One run of a job: which worker started it, through which launcher, how it ended."""

    attempt: int
    worker: str
    #: The worker process that ran the attempt.
    pid: int
    started_at: datetime
    ended_at: datetime | None = None
    outcome: str | None = None
    #: ``local`` (mpirun on the worker's host) or ``slurm`` (a batch job).
    launcher: str = "local"
    #: The mpirun process id (local) or the Slurm job id (slurm).
    launcher_id: str | None = None
    #: The solver's exit code (negative: killed by that signal), when known.
    exit_code: int | None = None


class ForkOrigin(BaseModel):
    """Where a fork starts: its parent job and the checkpoint step it goes on from."""

    job: str
    step: int


class ForkChild(BaseModel):
    """A job forked from this one, and the step it was forked at."""

    job: str
    step: int


class JobPublic(JobBase):
    """A job as the API shows it."""

    id: str
    seq: int
    name: str
    status: JobStatus
    message: str = ""
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None
    updated_at: datetime
    progress: Progress = Field(default_factory=Progress)
    modules: list[str] = Field(default_factory=list)
    exit_code: int | None = None
    attempts: list[Attempt] = Field(default_factory=list)
    cancel_requested: bool = False
    result_available: bool = False
    #: sha256 of the case as run and the solver's version, commit and build flags (lbdem.reuse),
    #: stored when the job completes.
    fingerprint: str | None = None
    #: The completed job whose result answered this one, which then did not run.
    reused_from: str | None = None
    #: The study this job is a member of.
    study: str | None = None
    #: The job and checkpoint step this one was forked from (POST /jobs/{id}/fork).
    forked_from: ForkOrigin | None = None
    #: The jobs forked from this one.
    forks: list[ForkChild] = Field(default_factory=list)


class JobsPublic(BaseModel):
    data: list[JobPublic]
    count: int


class CheckReport(BaseModel):
    """The solver's ``-check`` report, kept open for keys the solver adds."""

    model_config = ConfigDict(extra="allow")

    ok: bool
    errors: list[str] = Field(default_factory=list)
    warnings: list[str] = Field(default_factory=list)
    modules: list[str] = Field(default_factory=list)
    lattice: dict[str, Any] = Field(default_factory=dict)
    mach: float | None = None
    steps: int | None = None
    memory_bytes: int | None = None

    @field_validator("steps", "memory_bytes", mode="before")
    @classmethod
    def _whole(cls, value: Any) -> Any:
        """JSON numbers the solver wrote as reals (1.2e+20): whole numbers of any size."""
        if isinstance(value, float) and math.isfinite(value) and value == int(value):
            return int(value)
        return value
