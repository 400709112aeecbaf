#pragma once
/// The free body's lowest vibration modes at rest: how a mesh rings, and how fast its material's
/// damping stills it. Two densities that are one robot ring alike; the muscle calibration matches
/// only their statics.
#include <vector>

#include "softgait/elasticity.h"
#include "softgait/evolve/material.h"
#include "softgait/evolve/soft_body_model.h"

namespace softgait::evolve {

/// The largest mesh whose modes rest_modes computes: it solves a dense eigenproblem of 3 #V
/// unknowns (about 15 s at 1 000 vertices, growing as #V^3).
inline constexpr int kMaxModalVertices = 1500;

struct RestMode {
  double frequency_hz = 0;  ///< undamped natural frequency
  /// phi^T C phi / (2 omega phi^T M phi): the fraction of critical damping the simulation's damping
  /// matrix C gives this mode (M the lumped masses). C is the viscous moduli d mu', d lambda' (d the
  /// material's damping, mu' and lambda' its stable Neo-Hookean moduli) integrated as the
  /// elasticity is (NeoHookeanForce); a C equal to d K would give d omega / 2.
  double damping_ratio = 0;
};

/// The `count` lowest elastic (non-rigid) modes of the free body at rest, ascending in frequency:
/// the simulation's elastic stiffness under `elasticity` and its damping matrix, both at the rest
/// shape, against the model's lumped masses. Throws Error for a model above kMaxModalVertices
/// vertices or a count outside 1 .. 3 #V - 6.
std::vector<RestMode> rest_modes(const SoftBodyModel& model, const Material& material, Elasticity elasticity, int count);

}  // namespace softgait::evolve
