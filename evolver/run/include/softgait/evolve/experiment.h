#pragma once
/// An experiment configuration (experiment.json, docs/evolution.md): the evolution settings and
/// the simulation settings every evaluation uses. Defaults are the thesis's parameters.
#include <cstdint>
#include <optional>
#include <string>

#include "softgait/evolve/coevolution.h"
#include "softgait/evolve/simulate.h"

namespace softgait::evolve {

struct ExperimentSettings {
  EvolutionSettings evolution;
  SimSettings sim;
};

/// Parse experiment JSON; unknown keys and out-of-range values throw Error naming `file` and key.
ExperimentSettings parse_experiment(const std::string& text, const std::string& file);
/// "auto", "cg" or "direct": the experiment key linear_solver.
std::string to_string(LinearSolve linear);
/// read_file + parse_experiment.
ExperimentSettings read_experiment(const std::string& path);
/// The settings as experiment JSON (parse_experiment(format_experiment(s)) == s). `extra` (a JSON
/// object's text, may be empty) adds keys after them (the run folder's bundle, hash, version).
std::string format_experiment(const ExperimentSettings& settings, const std::string& extra_json = {});

/// Settings a command line gives over an experiment's (`--seed`, `--generations`, `--hours`,
/// `--steps`), each an experiment key of the same name.
struct Overrides {
  std::optional<long long> seed, generations, steps;
  std::optional<double> hours;
  std::string source = "the command line";  ///< where they came from, as errors name it
};
/// `settings` with `overrides` applied, each checked as parse_experiment checks its key (the same
/// bounds, so each setting is validated in one place); an error names the overrides' source and the key.
ExperimentSettings apply_overrides(const ExperimentSettings& settings, const Overrides& overrides);

}  // namespace softgait::evolve
