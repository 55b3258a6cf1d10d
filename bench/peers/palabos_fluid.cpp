// lbdem's fluid benchmark case in Palabos (Debian libplb 1.5r1):
// D3Q27 BGK, tau = 1, Guo forcing with a uniform body force along x,
// 96^3 nodes, fully periodic, double precision, one rank.
// Times `steps` calls of lattice.collideAndStream() after `warmup` calls
// and prints one JSON object with MLUPS.
//
// usage: palabos_fluid [n=96] [steps=100] [warmup=10] [force=1e-6]
//
// build (bench/peers/peers.py does it): Debian's libplb is built with MPI, so
//   mpicxx -O3 -march=native -DPLB_MPI_PARALLEL -DPLB_DEBIAN_VERSION='"1.5~r1+repack1-5"' \
//       -I/usr/include/palabos -I/usr/include/eigen3 palabos_fluid.cpp -o palabos_fluid \
//       -lplb -ltinyxml
// run it without mpirun (one rank); as root OpenMPI may want
// OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1.

#include "palabos3D.h"
// The generic template code (palabos3D.hh) minus multiGrid/, whose
// coarseGridProcessors3D.hh does not compile with GCC 12 (a vector::assign
// call with three iterators); this case uses no grid refinement.
#include <parallelism/headers3D.hh>
#include <latticeBoltzmann/headers3D.hh>
#include <core/headers3D.hh>
#include <basicDynamics/headers3D.hh>
#include <atomicBlock/headers3D.hh>
#include <multiBlock/headers3D.hh>
#include <dataProcessors/headers3D.hh>
#include <io/headers3D.hh>
#include <coProcessors/headers3D.hh>

#include <chrono>
#include <cstdio>
#include <cstdlib>

using namespace plb;

#ifndef PLB_DEBIAN_VERSION
#define PLB_DEBIAN_VERSION "unknown"
#endif

typedef double T;
#define DESCRIPTOR descriptors::ForcedD3Q27Descriptor

int main(int argc, char* argv[])
{
    plbInit(&argc, &argv);
    const plint n = argc > 1 ? std::atol(argv[1]) : 96;
    const plint steps = argc > 2 ? std::atol(argv[2]) : 100;
    const plint warmup = argc > 3 ? std::atol(argv[3]) : 10;
    const T force = argc > 4 ? std::atof(argv[4]) : 1e-6;
    const T tau = 1.0;

    MultiBlockLattice3D<T, DESCRIPTOR> lattice(
        n, n, n, new GuoExternalForceBGKdynamics<T, DESCRIPTOR>(1.0 / tau));
    lattice.periodicity().toggleAll(true);

    // uniform body force (force density, lattice units) along x
    setExternalVector(lattice, lattice.getBoundingBox(),
                      DESCRIPTOR<T>::ExternalField::forceBeginsAt,
                      Array<T, 3>(force, 0.0, 0.0));
    initializeAtEquilibrium(lattice, lattice.getBoundingBox(), (T)1.0,
                            Array<T, 3>(0.0, 0.0, 0.0));
    lattice.initialize();

    for (plint i = 0; i < warmup; ++i) lattice.collideAndStream();

    const auto start = std::chrono::steady_clock::now();
    for (plint i = 0; i < steps; ++i) lattice.collideAndStream();
    const double seconds = std::chrono::duration<double>(
        std::chrono::steady_clock::now() - start).count();

    // sanity: mean velocity along x grows by force/rho per step
    const T ux = computeAverage(*computeVelocityComponent(
        lattice, lattice.getBoundingBox(), 0));
    const double nodes = double(n) * n * n;
    std::printf("{\"peer\": \"palabos\", \"version\": \"1.5r1 (Debian libplb %s)\", "
                "\"lattice\": \"D3Q27\", \"descriptor\": \"ForcedD3Q27Descriptor\", "
                "\"dynamics\": \"GuoExternalForceBGKdynamics\", \"tau\": %g, "
                "\"force_x\": %g, \"n\": %ld, \"steps\": %ld, \"warmup\": %ld, "
                "\"seconds\": %.6f, \"mlups\": %.3f, \"mean_ux\": %.6e}\n",
                PLB_DEBIAN_VERSION, tau, force, (long)n, (long)steps, (long)warmup,
                seconds, nodes * steps / seconds / 1e6, (double)ux);
    return 0;
}
