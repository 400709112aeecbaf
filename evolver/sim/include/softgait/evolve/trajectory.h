#pragma once
/// A simulation with its trajectory kept: the centre of mass and the muscles' activations at every
/// step, and the node positions every few steps, for a user's own fitness, plots and analysis (the
/// Python module's simulate(record_every=...)).
#include <vector>

#include "softgait/evolve/simulate.h"

namespace softgait::evolve {

/// What simulate_recorded keeps, step by step from step 0 (the start: the rest shape moved by
/// start_offset) to the last step done (steps_done; fewer than asked when the run diverged). After
/// a retry with more substeps it holds the run that counts.
struct Trajectory {
  std::vector<double> time;    ///< #S + 1, s: step k is at k dt
  std::vector<Vec3> com;       ///< #S + 1, m: mass-weighted centre of mass (com.back() == com_end)
  /// (#S + 1) x #M, row k: whether muscle j is pulling at time k dt (muscle_active).
  std::vector<char> active;
  std::vector<long> frame_steps;  ///< #F steps at which the positions were kept: 0, every, 2 every, ..., the last
  std::vector<Vec3> positions;    ///< #F x #V node positions, frame f at [f #V, (f + 1) #V)
};

/// simulate() (bitwise the same SimResult) keeping `out`'s trajectory, with the node positions of
/// every `position_every`-th step and of the last (0: the centre of mass and activations only).
SimResult simulate_recorded(const SoftBodyModel& model, const Material& material, const std::vector<MuscleWave>& waves,
                            const SimSettings& settings, long position_every, Trajectory* out);

}  // namespace softgait::evolve
