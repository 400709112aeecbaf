// Bullet's own CG, kept apart: its template code (btConjugateGradient, btAlignedObjectArray) trips
// -Wmaybe-uninitialized when inlined here, which CMake silences for this file only.
#include "deformable_solvers.h"

namespace softgait::evolve::detail {

ReferenceSolver::ReferenceSolver(double tolerance, int max_iterations) {
  m_cg.setTolerance(tolerance);
  m_cg.m_maxIterations = max_iterations;
}

void ReferenceSolver::solveDeformableConstraints(btScalar solverdt) {
  // Bullet's explicit, projection branch of btDeformableBodySolver::solveDeformableConstraints,
  // keeping the iteration count its computeStep throws away.
  m_objective->computeResidual(solverdt, m_residual);
  m_objective->applyDynamicFriction(m_residual);
  const int it = m_cg.solve(*m_objective, m_dv, m_residual, false);
  ++m_stats.solves;
  m_stats.iterations += it;
  if (it >= m_cg.m_maxIterations) ++m_stats.capped;
  updateVelocity();
}

}  // namespace softgait::evolve::detail
