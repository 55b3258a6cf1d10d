"""lbdem's fluid benchmark case in lbmpy/pystencils.

D3Q27, SRT (BGK) with relaxation rate 1/tau = 1, Guo forcing with a uniform
body force (1e-6, 0, 0), compressible equilibrium, 96^3 nodes, fully
periodic, double precision, one thread (no OpenMP in the generated kernel;
run with OMP_NUM_THREADS=1).  Code generation and compilation are excluded
from the timing: `steps` time steps are timed after `warmup` steps, and
MLUPS = n^3 * steps / seconds.

Option sets (--options), the ones a performance-minded lbmpy user tries
(all with fixed loop sizes, fzyx layout, -Ofast -march=native, no OpenMP):
  pull          two-field pull stream-collide, ghost-layer periodicity via
                the data handling's synchronization_function (what
                LatticeBoltzmannStep does), no intrinsics
  pull_simd     as pull, plus intrinsic vectorization (AVX-512 on this
                CPU), 64-byte aligned fields, inner stride one
  pull_simd_nt  as pull_simd, plus nontemporal (streaming) stores
  pull_builtin  as pull, with the periodicity built into the kernel
                (LBMOptimisation.builtin_periodicity), no ghost-layer copies
  aa            in-place AA pattern (one field, even/odd kernels),
                periodicity via lbmpy's LBMPeriodicityHandling
  aa_simd       as aa, plus intrinsic vectorization
(LBMOptimisation.split, the other classic option, raises "Loop splitting
was requested, but is not implemented yet" in pystencils 2.0.)

Prints one JSON object per run.
usage: lbmpy_fluid.py [--options NAME] [--n 96] [--steps 40] [--warmup 4] [--repeats 1]
       lbmpy_fluid.py --check   (small grid: all option sets agree)
"""

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import lbmpy
import numpy as np
import pystencils as ps
from lbmpy import (
    ForceModel,
    LBMConfig,
    LBMOptimisation,
    LBStencil,
    Method,
    Stencil,
    create_lb_function,
)
from lbmpy.advanced_streaming import LBMPeriodicityHandling, Timestep
from lbmpy.macroscopic_value_kernels import (
    macroscopic_values_getter,
    macroscopic_values_setter,
)

# option set -> streaming pattern, periodicity, intrinsic SIMD, nontemporal stores
OPTION_SETS = {
    "pull": {"pattern": "pull", "periodicity": "ghost_copy", "simd": False, "nontemporal": False},
    "pull_simd": {
        "pattern": "pull",
        "periodicity": "ghost_copy",
        "simd": True,
        "nontemporal": False,
    },
    "pull_simd_nt": {
        "pattern": "pull",
        "periodicity": "ghost_copy",
        "simd": True,
        "nontemporal": True,
    },
    "pull_builtin": {
        "pattern": "pull",
        "periodicity": "in_kernel",
        "simd": False,
        "nontemporal": False,
    },
    "aa": {"pattern": "aa", "periodicity": "ghost_copy", "simd": False, "nontemporal": False},
    "aa_simd": {"pattern": "aa", "periodicity": "ghost_copy", "simd": True, "nontemporal": False},
}
TAU = 1.0
FORCE = (1e-6, 0.0, 0.0)


def kernel_config(settings):
    """pystencils config: the host CPU (compiled -march=native), no OpenMP,
    SIMD (the host's widest, AVX-512 here) on request."""
    simd = settings["simd"]
    target = ps.Target.auto_cpu() if simd else ps.Target.CurrentCPU
    # ghost_layers=1: update the inner nodes only (else the AA even kernel,
    # which touches no neighbour, would also sweep the ghost layer)
    config = ps.CreateKernelConfig(target=target, default_dtype="float64", ghost_layers=1)
    config.cpu.openmp.enable = False
    if simd:
        config.cpu.vectorize.enable = True
        config.cpu.vectorize.assume_aligned = True
        config.cpu.vectorize.assume_inner_stride_one = True
        config.cpu.vectorize.use_nontemporal_stores = settings["nontemporal"]
    return config


class Case:
    """One lattice built with one option set; step(k) advances k time steps."""

    def __init__(self, options, n, initial_velocity=None):
        self.options = options
        self.settings = settings = OPTION_SETS[options]
        self.n = n
        self.aa = aa = settings["pattern"] == "aa"
        self.ghost_copy = settings["periodicity"] == "ghost_copy"
        stencil = LBStencil(Stencil.D3Q27)
        self.dh = ps.create_data_handling((n, n, n), periodicity=True, default_target=ps.Target.CPU)
        alignment = 64 if settings["simd"] else False
        src = self.dh.add_array("pdfs", values_per_cell=27, layout="fzyx", alignment=alignment)
        self.dh.add_array("rho", values_per_cell=1, layout="fzyx")
        self.dh.add_array("u", values_per_cell=3, layout="fzyx")
        config = kernel_config(settings)
        # symbolic fields taken from the data handling: fixed loop sizes
        optimisation = LBMOptimisation(symbolic_field=src)
        if not aa:
            dst = self.dh.add_array(
                "pdfs_tmp", values_per_cell=27, layout="fzyx", alignment=alignment
            )
            optimisation = LBMOptimisation(
                symbolic_field=src,
                symbolic_temporary_field=dst,
                builtin_periodicity=(not self.ghost_copy,) * 3,
            )

        def lb_config(streaming_pattern, timestep=Timestep.BOTH):
            return LBMConfig(
                stencil=stencil,
                method=Method.SRT,
                relaxation_rate=1.0 / TAU,
                compressible=True,
                force_model=ForceModel.GUO,
                force=FORCE,
                streaming_pattern=streaming_pattern,
                timestep=timestep,
            )

        if aa:
            self.kernels = [
                create_lb_function(
                    lbm_config=lb_config("aa", t), lbm_optimisation=optimisation, config=config
                )
                for t in (Timestep.EVEN, Timestep.ODD)
            ]
            self.periodicity = LBMPeriodicityHandling(
                stencil, self.dh, "pdfs", streaming_pattern="aa"
            )
        else:
            self.kernels = [
                create_lb_function(
                    lbm_config=lb_config("pull"), lbm_optimisation=optimisation, config=config
                )
            ]
            self.sync = self.dh.synchronization_function(
                ["pdfs"], stencil.name, stencil_restricted=True
            )
        self.method = self.kernels[0].method
        self.time_steps = 0
        self._initialise(initial_velocity)

    def _initialise(self, initial_velocity):
        """PDFs at equilibrium (with Guo's velocity shift) for rho = 1 and u."""
        self.dh.fill("rho", 1.0, ghost_layers=True)
        self.dh.fill("u", 0.0, ghost_layers=True)
        if initial_velocity is not None:
            self.dh.cpu_arrays["u"][1:-1, 1:-1, 1:-1, :] = initial_velocity
        pdfs, rho, u = (self.dh.fields[name] for name in ("pdfs", "rho", "u"))
        setter = macroscopic_values_setter(self.method, rho.center, u.center_vector, pdfs)
        self.dh.run_kernel(
            ps.create_kernel(setter, ps.CreateKernelConfig(ghost_layers=0)).compile()
        )
        getter = macroscopic_values_getter(self.method, rho.center, u.center_vector, pdfs)
        self._getter = ps.create_kernel(getter, ps.CreateKernelConfig(ghost_layers=0)).compile()

    def step(self, k):
        dh = self.dh
        for _ in range(k):
            if self.aa:
                # each kernel is followed by the periodic copies its
                # timestep needs (lbmpy's `prev_timestep` convention)
                parity = self.time_steps % 2
                dh.run_kernel(self.kernels[parity])
                self.periodicity((Timestep.EVEN, Timestep.ODD)[parity])
            else:
                if self.ghost_copy:
                    self.sync()
                dh.run_kernel(self.kernels[0])
                dh.swap("pdfs", "pdfs_tmp")
            self.time_steps += 1

    def periodic_copies(self, k):
        """Only the ghost-layer copies of k time steps (to cost them)."""
        for t in range(k):
            if self.aa:
                self.periodicity((Timestep.EVEN, Timestep.ODD)[t % 2])
            elif self.ghost_copy:
                self.sync()

    def velocity(self):
        """Velocity field (Guo: includes F/2), valid after an even number of steps."""
        assert self.time_steps % 2 == 0
        self.dh.run_kernel(self._getter)
        return self.dh.cpu_arrays["u"][1:-1, 1:-1, 1:-1, :].copy()


def run(options, n, steps, warmup, repeats=1):
    """Build the case once (code generation untimed), then per repeat: warm
    up, time `steps` steps, cost the periodic copies. One dict per repeat."""
    steps += steps % 2  # AA: keep the layout standard at the end
    warmup += warmup % 2
    build_start = time.perf_counter()
    case = Case(options, n)
    build_seconds = time.perf_counter() - build_start
    results = []
    for repeat in range(repeats):
        case.step(warmup)
        start = time.perf_counter()
        case.step(steps)
        seconds = time.perf_counter() - start
        mean_ux = float(case.velocity()[..., 0].mean())
        start = time.perf_counter()
        case.periodic_copies(steps)
        copy_seconds = time.perf_counter() - start
        results.append(
            {
                "peer": "lbmpy",
                "options": options,
                "repeat": repeat,
                "lbmpy": lbmpy.__version__,
                "pystencils": ps.__version__,
                "settings": OPTION_SETS[options],
                "lattice": "D3Q27",
                "method": "SRT",
                "force_model": "GUO",
                "tau": TAU,
                "force_x": FORCE[0],
                "n": n,
                "steps": steps,
                "warmup": warmup,
                "build_seconds": round(build_seconds, 3),
                "seconds": round(seconds, 6),
                "mlups": round(n**3 * steps / seconds / 1e6, 3),
                "mean_ux": mean_ux,
                # the periodic ghost-layer copies alone, timed separately, as a
                # share of the time loop (0 where the kernel does the periodicity)
                "periodic_copy_share": round(copy_seconds / seconds, 3),
                "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
            }
        )
    return results


def check(n=16, steps=10):
    """All option sets give the same velocity field for a periodic shear wave."""
    x = np.arange(n)
    wave = np.zeros((n, n, n, 3))
    wave[..., 0] = 0.01 * np.sin(2 * np.pi * x / n)[None, :, None]  # u_x(y)
    wave[..., 2] = 0.01 * np.cos(2 * np.pi * x / n)[:, None, None]  # u_z(x)
    fields = {}
    for options in OPTION_SETS:
        case = Case(options, n, initial_velocity=wave)
        case.step(steps)
        fields[options] = case.velocity()
    reference = fields["pull"]
    deviation = {k: float(np.abs(v - reference).max()) for k, v in fields.items()}
    decay = float(np.abs(reference[..., 0]).max() / 0.01)
    nu = (TAU - 0.5) / 3
    expected_decay = float(np.exp(-nu * (2 * np.pi / n) ** 2 * steps))
    print(
        json.dumps(
            {
                "check": "shear wave",
                "n": n,
                "steps": steps,
                "max_abs_deviation_from_pull": deviation,
                "ux_amplitude_ratio": decay,
                "viscous_decay": expected_decay,
            }
        )
    )
    # the pull variants agree to round-off; AA ends a step after streaming,
    # pull after collision, so AA differs by one streaming's phase (~1e-8 here)
    assert all(d < 1e-14 for k, d in deviation.items() if k.startswith("pull")), deviation
    assert all(d < 1e-6 for d in deviation.values()), deviation
    assert abs(decay / expected_decay - 1) < 1e-2, (decay, expected_decay)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--options", choices=list(OPTION_SETS), default="aa_simd")
    parser.add_argument("--n", type=int, default=96)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--warmup", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=1, help="timed runs after one build")
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args()
    if args.check:
        check()
    else:
        for result in run(args.options, args.n, args.steps, args.warmup, args.repeats):
            print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
