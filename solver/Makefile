# Builds build/lbdem with PETSc's own compiler and flags (pkg-config PETSc).
# -ffp-contract=off and no -ffast-math: vector and remainder loops round alike, so results do
# not depend on the rank count (DESIGN.md principle 3). -fno-math-errno and -fno-trapping-math
# change no value: sqrt is one instruction instead of a test and a library call for errno, which
# nothing reads, and selects between computed values vectorize (no exception is ever unmasked).

PETSC_PC  ?= PETSc
CC        := mpicc
CPPFLAGS  += $(shell pkg-config --cflags $(PETSC_PC)) -I/usr/include/hdf5/openmpi
CFLAGS    ?= -O3 -march=native
# Always, after whatever CFLAGS the user gives (make CFLAGS=... replaces the line above only).
LBDEM_CFLAGS := -std=gnu11 -Wall -Wextra -Wno-unused-parameter -ffp-contract=off -fno-fast-math -fno-math-errno -fno-trapping-math -MMD -MP
LDLIBS    += $(shell pkg-config --libs $(PETSC_PC)) -L/usr/lib/x86_64-linux-gnu/hdf5/openmpi -lhdf5 -lm

SRC   := $(wildcard src/*.c src/*/*.c)
OBJ   := $(SRC:src/%.c=build/obj/%.o)

build/lbdem: $(OBJ) build/coverage_check build/kernel_check
	$(CC) $(CFLAGS) $(LBDEM_CFLAGS) -o $@ $(OBJ) $(LDLIBS)

# The coverage against exact geometry (tests/solver/test_coverage.py).
build/coverage_check: test/coverage_check.c build/obj/coupling/coverage.o
	$(CC) $(CFLAGS) $(LBDEM_CFLAGS) -o $@ $^ -lm

# The PSM row kernel against the plain one where no solid covers (tests/solver/test_psm_kernel.py).
build/kernel_check: test/kernel_check.c build/obj/fluid/kernels.o
	$(CC) $(CFLAGS) $(LBDEM_CFLAGS) -o $@ $^ -lm

# The particle loops (drift, pair sweep, contact lanes) run a quarter faster, and the fluid
# kernel 5-10%, in 512-bit vectors where the CPU has them (no value changes).
build/obj/particles/%.o build/obj/fluid/kernels.o: LBDEM_CFLAGS += -mprefer-vector-width=512

# The commit and the compile line that the result's provenance names (src/provenance.c), in a
# stamp that changes only when they do: provenance.o is rebuilt then, and only then.
GIT_COMMIT  := $(shell sh git-commit.sh)
BUILD_FLAGS := $(CC) $(CFLAGS) $(LBDEM_CFLAGS)
build/provenance.stamp: FORCE
	@mkdir -p build
	@echo '$(GIT_COMMIT) $(BUILD_FLAGS)' | cmp -s - $@ || echo '$(GIT_COMMIT) $(BUILD_FLAGS)' > $@
build/obj/provenance.o build/fluid-only/obj/provenance.o: build/provenance.stamp
build/obj/provenance.o build/fluid-only/obj/provenance.o: CPPFLAGS += -DLBDEM_GIT_COMMIT='"$(GIT_COMMIT)"' -DLBDEM_BUILD_FLAGS='"$(BUILD_FLAGS)"'

build/obj/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) $(LBDEM_CFLAGS) -c -o $@ $<

# The clear fluid's baseline for bench/fluid.py: the same solver with the PSM's pass and covered
# nodes compiled out of the fluid's step (it refuses a scene that couples fluid and particles).
FLUID_ONLY_OBJ := $(SRC:src/%.c=build/fluid-only/obj/%.o)

build/fluid-only/lbdem: $(FLUID_ONLY_OBJ)
	$(CC) $(CFLAGS) $(LBDEM_CFLAGS) -o $@ $(FLUID_ONLY_OBJ) $(LDLIBS)

build/fluid-only/obj/particles/%.o build/fluid-only/obj/fluid/kernels.o: LBDEM_CFLAGS += -mprefer-vector-width=512

build/fluid-only/obj/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) -DLBDEM_FLUID_ONLY $(CFLAGS) $(LBDEM_CFLAGS) -c -o $@ $<

clean:
	rm -rf build

.PHONY: clean FORCE
FORCE:
-include $(OBJ:.o=.d) $(FLUID_ONLY_OBJ:.o=.d)
