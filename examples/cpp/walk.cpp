// A random gait on a bundle's density, simulated with softgait's libraries: prints the distance the
// body travelled to 17 digits, the same double `softgait-evolve eval BUNDLE --seed SEED --density
// DENSITY --steps STEPS` prints for the same arguments.
//   walk BUNDLE SEED DENSITY STEPS
#include <cstdio>
#include <cstdlib>
#include <string>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/evolve/problem.h"
#include "softgait/evolve/simulate.h"

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: walk BUNDLE SEED DENSITY STEPS\n");
    return 2;
  }
  try {
    namespace ev = softgait::evolve;
    const softgait::Bundle bundle = softgait::read_bundle(argv[1]);
    ev::SimSettings settings;
    settings.steps = std::atol(argv[4]);
    const ev::Problem problem(bundle, {argv[3]}, settings);
    const ev::Candidate genome = ev::eval_seed_candidate(std::strtoull(argv[2], nullptr, 10),
                                                         problem.muscle_names(argv[3]).size());
    const ev::SimResult r = ev::simulate(problem.model(argv[3]), genome.properties, genome.gait, settings);
    std::printf("%s %.17g\n", r.status == ev::SimStatus::Ok ? "ok" : "diverged", r.distance);
    return 0;
  } catch (const softgait::Error& e) {
    std::fprintf(stderr, "walk: %s\n", e.what());
    return 1;
  }
}
