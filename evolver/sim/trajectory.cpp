#include "softgait/evolve/trajectory.h"

#include "softgait/error.h"

namespace softgait::evolve {

namespace {

void add_step(const SoftBodyModel& model, const std::vector<MuscleWave>& waves, const SimSettings& s, long step,
              const std::vector<Vec3>& x, bool keep_positions, Trajectory* out) {
  const double t = double(step) * s.dt;
  out->time.push_back(t);
  out->com.push_back(centre_of_mass(model, x));
  for (const MuscleWave& w : waves) out->active.push_back(muscle_active(w, t) ? 1 : 0);
  if (keep_positions) {
    out->frame_steps.push_back(step);
    out->positions.insert(out->positions.end(), x.begin(), x.end());
  }
}

}  // namespace

SimResult simulate_recorded(const SoftBodyModel& model, const Material& material, const std::vector<MuscleWave>& waves,
                            const SimSettings& settings, long position_every, Trajectory* out) {
  if (position_every < 0)
    throw Error("record_every: expected 0 (no positions) or a positive step count, found " + std::to_string(position_every));
  const bool positions = position_every > 0;
  const auto restart = [&] {
    *out = Trajectory{};
    std::vector<Vec3> start = model.rest_positions();
    for (Vec3& p : start) p += settings.start_offset;
    add_step(model, waves, settings, 0, start, positions, out);
  };
  restart();
  const SimResult r = simulate(model, material, waves, settings, [&](long step, const std::vector<Vec3>& x) {
    if (step == 1) restart();  // a retry with more substeps starts again
    add_step(model, waves, settings, step, x, positions && step % position_every == 0, out);
  });
  // The step a run diverged at is not passed to the callback (so a retry that diverged at its first
  // step never restarted the record); the last step's positions are kept even when it is not a
  // multiple of position_every.
  if (r.status == SimStatus::Diverged && r.steps_done == 1) restart();
  if (static_cast<long>(out->time.size()) == r.steps_done) {
    add_step(model, waves, settings, r.steps_done, r.final_positions, positions, out);
  } else if (positions && out->frame_steps.back() != r.steps_done) {
    out->frame_steps.push_back(r.steps_done);
    out->positions.insert(out->positions.end(), r.final_positions.begin(), r.final_positions.end());
  }
  return r;
}

}  // namespace softgait::evolve
