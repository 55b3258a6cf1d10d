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

build/lbdem: $(OBJ) build/coverage_check
	$(CC) $(CFLAGS) $(LBDEM_CFLAGS) -o $@ $(OBJ) $(LDLIBS)

# The coverage against exact geometry (tests/solver/test_coverage.py).
build/coverage_check: test/coverage_check.c build/obj/coupling/coverage.o
	$(CC) $(CFLAGS) $(LBDEM_CFLAGS) -o $@ $^ -lm

# The particle loops (drift, pair sweep, contact lanes) run a quarter faster in 512-bit vectors
# where the CPU has them (no effect elsewhere; no value changes).
build/obj/particles/%.o build/obj/fluid/kernels.o: LBDEM_CFLAGS += -mprefer-vector-width=512

build/obj/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) $(LBDEM_CFLAGS) -c -o $@ $<

clean:
	rm -rf build

.PHONY: clean
-include $(OBJ:.o=.d)
