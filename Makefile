# lbdem: the one entry point. `make demo` and `make test` each install what they need first.
SHELL   := /bin/bash
VENV    := .venv
PYTHON  := $(VENV)/bin/python
SOLVER  := solver/build/lbdem
RANKS   ?= 2
PORT    ?= 8000

# Open MPI runs as root here and with more ranks than cores in the tests.
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export OMPI_MCA_rmaps_base_oversubscribe := 1
# One host, no fabric: Open MPI's ob1 over shared memory. Probing for UCX (which this Open MPI
# cannot open) costs 0.2 s of every process start (a -check takes 0.19 s instead of 0.41), and
# the tests start thousands.
export OMPI_MCA_pml ?= ob1
MPIRUN  := mpirun --allow-run-as-root --oversubscribe

APT_PACKAGES := build-essential pkg-config petsc-dev libopenmpi-dev openmpi-bin libhdf5-openmpi-dev hdf5-tools redis-server python3-venv
# The web page's browser tests (tests/service/test_web_ui.py) drive Debian's Chromium; the
# Docker image builds with APT_TEST_PACKAGES= so the service's image carries no browser.
APT_TEST_PACKAGES ?= chromium chromium-driver
# make bench compares the DEM with LIGGGHTS (bench/dem.py) and the fluid with Palabos (bench/peers),
# Debian's packages, and with lbmpy from PyPI (lbmpy 2.1 needs Python 3.12; Debian 12 has 3.11).
BENCH_PACKAGES := liggghts libplb-dev
BENCH_PIP := lbmpy==2.0 pystencils==2.0 py-cpuinfo==9.0.0
# Only the tests of the slurm launcher need these (a one-host Slurm: make slurm-up).
SLURM_PACKAGES := slurm-wlm munge
SLURM_DIR ?= out/slurm

.PHONY: deps slurm-deps bench-deps build lint test demo scaled segregation-seeds bench fuzz keys regress verify small-particles viscosity serve slurm-up slurm-down clean

deps: .deps-stamp slurm-deps

slurm-deps:
	@if ! dpkg -s $(SLURM_PACKAGES) >/dev/null 2>&1; then \
	  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $(SLURM_PACKAGES); fi

.deps-stamp: service/pyproject.toml
	@if ! dpkg -s $(APT_PACKAGES) $(APT_TEST_PACKAGES) >/dev/null 2>&1; then \
	  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $(APT_PACKAGES) $(APT_TEST_PACKAGES); fi
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -e 'service[dev]'
	touch $@

build: .deps-stamp
	$(MAKE) -C solver

# ruff (service/pyproject.toml's rules; ruff.toml adds the tests, bench/ and cases/) and mypy,
# run from service/ so that it reads its own strict configuration.
LINT_PATHS := service tests bench cases
lint: .deps-stamp
	$(VENV)/bin/ruff check $(LINT_PATHS)
	$(VENV)/bin/ruff format --check $(LINT_PATHS)
	cd service && $(abspath $(VENV))/bin/mypy lbdem

test: build slurm-deps
	$(VENV)/bin/pytest tests

demo: build
	mkdir -p out/demo
	cd out/demo && $(MPIRUN) -n $(RANKS) ../../$(SOLVER) ../../cases/demo.yaml -output demo.h5
	$(PYTHON) -m lbdem.cli plot out/demo/demo.h5 --out out/demo
	@echo "demo: result in out/demo/demo.h5, plots in out/demo/"

# The scaled-down cases of cases/scaled/ (migration, segregation; under half an hour each on one
# core; cases/scaled/README.md has their plots): SCALED=name runs one of them.
SCALED ?= p2-phi030-migration b2-phi030-segregation
scaled: build
	for c in $(SCALED); do \
	  mkdir -p out/scaled/$$c && (cd out/scaled/$$c && $(MPIRUN) -n $(RANKS) ../../../$(SOLVER) ../../../cases/scaled/$$c.yaml -output $$c.h5) && \
	  $(PYTHON) -m lbdem.cli plot out/scaled/$$c/$$c.h5 --out out/scaled/$$c || exit 1; done

# B2's segregation over packing seeds (cases/scaled/README.md): one run of b2-phi030-segregation
# per seed in SEEDS, each on RANKS ranks, then their mean and standard error by
# cases/scaled/ensemble.py into out/scaled/b2-seeds/ (a seed took 29 minutes on one rank).
SEEDS ?= 1 2 3 4
segregation-seeds: build
	for s in $(SEEDS); do d=out/scaled/b2-seeds/seed$$s; mkdir -p $$d && \
	  (cd $$d && $(MPIRUN) -n $(RANKS) ../../../../$(SOLVER) ../../../../cases/scaled/b2-phi030-segregation.yaml \
	    -particles_seed $$s -output b2-phi030-segregation.h5) || exit 1; done
	$(PYTHON) cases/scaled/ensemble.py out/scaled/b2-seeds $(foreach s,$(SEEDS),out/scaled/b2-seeds/seed$(s)/b2-phi030-segregation.h5)

bench-deps: .deps-stamp
	@if ! dpkg -s $(BENCH_PACKAGES) >/dev/null 2>&1; then \
	  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $(BENCH_PACKAGES); fi
	$(VENV)/bin/pip install -q $(BENCH_PIP)

bench: build solver/build/stream solver/build/pattern bench-deps
	$(MAKE) -C solver build/fluid-only/lbdem
	$(PYTHON) bench/fluid.py
	$(PYTHON) bench/dem.py
	$(PYTHON) bench/psm.py
	$(PYTHON) bench/scaling.py
	$(PYTHON) bench/snapshots.py

# The tiny cases of cases/regression against their references (tests/solver/test_regression.py
# runs the same in `make test`).
regress: build
	$(PYTHON) cases/regression/regress.py

# Error against run time over a ladder of resolutions for each verification case (issue 9):
# out/verify/$(LADDER)/report.md with the plot, the orders and the needed-resolution table.
# LADDER=full (about 35 minutes on one core, then the viscosity ladder's 40 CPU minutes) or reduced
# (about 7; tests/solver/test_verify.py).
LADDER ?= full
verify: build
	$(PYTHON) cases/verification/verify.py --ladder $(LADDER)
	if [ "$(LADDER)" = full ]; then $(PYTHON) cases/verification/viscosity.py; fi

# The smallest particles (issue 22, items 2 and 3): the array and settling drag at a/dx = 2.5 to 8,
# tau = 0.6 to 1.5, for each hydrodynamic radius, and the fit of the fitted radius' delta(tau,
# a/dx): docs/verification/small_particles.md, .csv, .json, .png (about 40 CPU minutes; the runs
# are cached in out/small_particles, so a second make redoes only the report).
small-particles: build
	$(PYTHON) cases/verification/small_particles.py

# The key reference of cases/README.md, from the solver's key table (lbdem -keys; tests/solver/test_keys.py
# fails when the two differ).
keys: build
	$(PYTHON) cases/keys.py

# Suspension viscosity (issue 22, item 1, reduced): the channel's eta_s = G W^2 / (12 <u>) of
# monodisperse suspensions at phi = 0.05 to 0.4, W/a = 16 and 24, three seeds, against
# Einstein-Batchelor and Krieger-Dougherty: docs/verification/viscosity.md, .csv, .json, .png
# (about 40 CPU minutes; runs cached in out/viscosity).
viscosity: build
	$(PYTHON) cases/verification/viscosity.py

# Many more mutated cases than CI draws, from a random seed (or LBDEM_FUZZ_SEED=N to replay one).
LBDEM_FUZZ_EXAMPLES ?= 3000
fuzz: build
	@seed=$${LBDEM_FUZZ_SEED:-$$(od -An -N4 -tu4 /dev/urandom | tr -d ' ')}; \
	echo "fuzz: LBDEM_FUZZ_SEED=$$seed LBDEM_FUZZ_EXAMPLES=$(LBDEM_FUZZ_EXAMPLES)"; \
	LBDEM_FUZZ_SEED=$$seed LBDEM_FUZZ_EXAMPLES=$(LBDEM_FUZZ_EXAMPLES) $(VENV)/bin/pytest -p no:cacheprovider tests/fuzz \
	  || { echo "fuzz: failed; replay with: make fuzz LBDEM_FUZZ_SEED=$$seed LBDEM_FUZZ_EXAMPLES=$(LBDEM_FUZZ_EXAMPLES)"; exit 1; }

solver/build/stream: bench/stream.c
	mkdir -p solver/build
	gcc -O3 -march=native -fno-tree-loop-distribute-patterns -o $@ $<

# The fluid kernel's memory pattern without its arithmetic: the copy limits of bench/fluid.py
# (in 512-bit vectors where the CPU has them, as the kernel).
solver/build/pattern: bench/pattern.c solver/src/fluid/lattice.h
	mkdir -p solver/build
	gcc -O3 -march=native -mprefer-vector-width=512 -o $@ $<

serve: build
	PORT=$(PORT) bash service/scripts/serve.sh

# A one-host Slurm under $(SLURM_DIR) for LBDEM_LAUNCHER=slurm; prints the SLURM_CONF to export.
slurm-up: slurm-deps
	bash service/scripts/slurm-local.sh up $(SLURM_DIR)

slurm-down:
	bash service/scripts/slurm-local.sh down $(SLURM_DIR)

clean:
	$(MAKE) -C solver clean
	rm -rf out .deps-stamp
