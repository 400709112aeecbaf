#include <filesystem>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/evolve/problem.h"
#include "softgait/evolve/genome.h"
#include "softgait/evolve/replay.h"
#include "softgait/evolve/run.h"
#include "softgait/evolve/run_folder.h"

namespace softgait::evolve {

namespace fs = std::filesystem;

ReplayResult replay_genome(const ReplayRequest& request) {
  const bool is_run = fs::is_directory(request.source);
  const RunFolder run(request.source);
  const std::string genome_path = is_run ? run.best_file() : request.source;
  ReplayOptions options = request.options;
  std::string bundle_dir = request.bundle, config = request.config;
  const GenomeContext context = genome_context(genome_path);
  if (config.empty()) config = context.config;  // RUN/best.json: the run's settings
  if (is_run) {
    if (bundle_dir.empty()) bundle_dir = run.config().bundle;
    if (options.out_dir.empty()) options.out_dir = run.replay_dir();
  }
  if (bundle_dir.empty() && !context.config.empty()) bundle_dir = read_run_config(context.config).bundle;
  if (bundle_dir.empty()) throw Error("replay: a bundle folder is required with a genome file");
  if (options.out_dir.empty()) throw Error("replay: -o: an output folder is required");
  const SimSettings sim = settings_with_steps(config, request.steps).sim;

  std::string density = request.density.empty() ? context.density : request.density;
  const Bundle bundle = read_bundle(bundle_dir);
  if (density.empty()) density = bundle.manifest.densities.front().name;
  const Density& d = bundle.density(density);
  const Problem problem(bundle, {density}, sim);
  const Genome genome = read_genome(genome_path, problem.muscle_names(density));
  std::vector<int> surface_to_tet;
  const SurfaceMesh surface = boundary_surface(d.tet, &surface_to_tet);
  if (options.title.empty()) options.title = fs::path(request.source).filename().string() + " on " + density;
  return replay(problem.model(density), d.muscles, genome.properties, genome.gait, problem.sim(), surface,
                surface_to_tet, options);
}

}  // namespace softgait::evolve
