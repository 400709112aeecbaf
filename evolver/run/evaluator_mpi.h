#pragma once
// Internal: the MPI back end's entry points for make_evaluator (evaluator_mpi.cpp, the one file
// that includes mpi.h).
#include <memory>

#include "softgait/evolve/evaluator.h"

namespace softgait::evolve::detail {

/// This process's rank in that launch; 0 without mpirun.
int mpi_launch_rank();
/// Rank 0's evaluator over ranks 1..N-1 (initialises MPI; its destructor finalises it).
std::unique_ptr<Evaluator> make_mpi_evaluator();

}  // namespace softgait::evolve::detail
