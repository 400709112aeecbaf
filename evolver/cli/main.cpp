// softgait-evolve: evolve gaits and material properties of a soft robot bundle (run, resume, experiment tables),
// evaluate one genome (eval), measure how genomes rank across densities (transfer), and show results
// (replay, plot, report). Parses arguments, fills one options struct, calls the library.
#include <CLI/CLI.hpp>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

#include "softgait/error.h"
#include "softgait/parallel.h"
#include "softgait/version.h"
#include "softgait/evolve/evaluator.h"
#include "softgait/evolve/experiment_table.h"
#include "softgait/evolve/fidelity.h"
#include "softgait/evolve/plot.h"
#include "softgait/evolve/replay.h"
#include "softgait/evolve/report.h"
#include "softgait/evolve/run.h"
#include "softgait/evolve/transfer.h"

namespace {

void print_progress(const softgait::evolve::Progress& p) {
  std::fprintf(stderr, "%s\n", softgait::evolve::format_progress(p).c_str());
}

// SIGTERM (what a scheduler sends at the end of a job) and SIGINT (Ctrl-C) ask the run to stop at the
// next evaluation boundary (request_stop): it returns with the folder of its last finished generation
// and the program exits 128 + the signal. A second signal ends the process at once; every file of the
// run folder is written by rename, so the last checkpoint is intact either way. Under mpirun rank 0
// exits at once on SIGTERM (mpirun sends it when a rank has died, and rank 0 may be waiting on it).
char g_stop_message[4096];
size_t g_stop_length = 0;

void on_second_signal_or_mpi(int signal) {
  if (::write(STDERR_FILENO, g_stop_message, g_stop_length) < 0) {}
  ::_exit(128 + signal);
}

void on_stop_signal(int signal) {
  if (softgait::evolve::stop_requested() != 0) on_second_signal_or_mpi(signal);
  softgait::evolve::request_stop(signal);
}

void handle_stop_signals(const std::string& folder, const std::string& continue_with) {
  if (softgait::evolve::is_mpi_worker()) return;
  const bool mpi = softgait::evolve::mpi_launch_size() > 1;
  const int n = std::snprintf(g_stop_message, sizeof g_stop_message,
                              "softgait-evolve: %s: stopped %s; its last checkpoint is intact: continue with `%s`\n",
                              folder.c_str(),
                              mpi ? "by SIGTERM (a rank failed or the job was cancelled)"
                                  : "at once by a second signal",
                              continue_with.c_str());
  g_stop_length = n > 0 ? std::min(static_cast<size_t>(n), sizeof g_stop_message - 1) : 0;
  struct sigaction action {};
  action.sa_handler = mpi ? on_second_signal_or_mpi : on_stop_signal;
  sigemptyset(&action.sa_mask);
  ::sigaction(SIGTERM, &action, nullptr);
  if (!mpi) ::sigaction(SIGINT, &action, nullptr);
}

const char* signal_name(int signal) { return signal == SIGINT ? "SIGINT" : signal == SIGTERM ? "SIGTERM" : "a signal"; }

// The line a run stopped by a signal ends with; returns the exit status, 128 + the signal.
int report_stop(const std::string& folder, int signal, long long next_generation, const std::string& continue_with) {
  const std::string done = next_generation > 0 ? "after generation " + std::to_string(next_generation - 1) +
                                                     " (the last in log.csv and the checkpoint)"
                                               : "before generation 0 finished";
  std::fprintf(stderr, "softgait-evolve: %s: stopped by %s %s; continue with `%s`\n", folder.c_str(),
               signal_name(signal), done.c_str(), continue_with.c_str());
  return 128 + signal;
}

// --threads of run, resume, transfer and experiment, held to the library's rule with its message
// (thread_request_error) once CLI11 has read the number.
CLI::Option* add_threads_option(CLI::App* command, int& threads) {
  return command->add_option_function<int>(
      "--threads",
      [&threads](const int& requested) {
        if (const std::string e = softgait::thread_request_error(requested); !e.empty())
          throw CLI::ValidationError("--threads", e);
        threads = requested;
      },
      "evaluation threads (0: one per usable CPU)");
}

// The experiment command once parsed: its plan, its list of runs, or the table itself (stopped by
// a signal with every finished generation kept, or one run of it). Returns the exit status.
int experiment_command(softgait::evolve::TableOptions& table, bool print_plan, bool list_runs) {
  namespace ev = softgait::evolve;
  if (print_plan) {
    std::cout << ev::format_table_plan(ev::plan_table(table));
    return 0;
  }
  if (list_runs) {
    std::cout << ev::format_run_list(ev::plan_table(table));
    return 0;
  }
  if (table.out.empty()) throw softgait::Error("-o: a table folder is required");
  table.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
  const std::string continue_with = "softgait-evolve experiment " + table.spec + " -o " + table.out +
                                    (table.bundle.empty() ? "" : " --bundle " + table.bundle);
  handle_stop_signals(table.out, continue_with);
  const ev::TableResult r = ev::run_table(table);
  if (r.stopped_by) {
    std::fprintf(stderr, "softgait-evolve: %s: stopped by %s; every finished generation is kept: continue with `%s`\n",
                 table.out.c_str(), signal_name(r.stopped_by), continue_with.c_str());
    return 128 + r.stopped_by;
  }
  if (table.only_run) {
    std::fprintf(stderr, "softgait-evolve: %s: run %lld of %zu %s; once every run is, `softgait-evolve experiment %s -o %s` writes the table\n",
                 table.out.c_str(), *table.only_run, r.plan.runs.size(),
                 !r.runs.empty() && r.runs.front().finished ? "finished" : "not finished", table.spec.c_str(),
                 table.out.c_str());
    return 0;
  }
  for (const char* f : {"table.md", "table.csv", "runs.csv", "fitness.png"})
    std::printf("wrote %s/%s\n", table.out.c_str(), f);
  return 0;
}

}  // namespace

// Declares each subcommand's options beside the variables they fill (CLI11 binds options by
// reference, so they live here) and hands the parsed command to the library: a table of options
// more than logic, long by nature.
int main(int argc, char** argv) {
  namespace ev = softgait::evolve;
  CLI::App app{"softgait-evolve: co-evolve the gait and material properties of a soft robot"};
  app.set_version_flag("--version", softgait::version_line("softgait-evolve") + "\n" + ev::physics_version());
  app.require_subcommand(1);

  ev::RunOptions run;
  bool print_config = false;
  long long seed = 0, generations = 0;
  double hours = 0;
  long long steps = 0;
  CLI::App* run_cmd = app.add_subcommand("run", "start a new run");
  run_cmd->add_option("bundle", run.bundle, "bundle folder")->required();
  run_cmd->add_option("--config", run.config, "experiment JSON (default: built-in defaults)");
  run_cmd->add_option("-o,--out", run.out, "run folder to create");
  auto* seed_opt = run_cmd->add_option("--seed", seed, "random seed");
  auto* gen_opt = run_cmd->add_option("--generations", generations, "generation budget");
  auto* hours_opt = run_cmd->add_option("--hours", hours, "wall-time budget in hours (0: none)");
  add_threads_option(run_cmd, run.threads);
  auto* steps_opt = run_cmd->add_option("--steps", steps, "simulation steps per evaluation");
  run_cmd->add_flag("--print-config", print_config, "print the resolved settings as JSON and exit");

  std::string resume_dir;
  int resume_threads = 0;
  CLI::App* resume_cmd = app.add_subcommand("resume", "continue an interrupted run");
  resume_cmd->add_option("run", resume_dir, "run folder")->required();
  add_threads_option(resume_cmd, resume_threads);
  ev::ResumeChanges resume_changes;
  resume_cmd->add_option("--bundle", resume_changes.bundle, "the run's bundle in a new place (checked against its hash)");
  resume_cmd->add_option("--generations", resume_changes.generations, "a larger generation budget (recorded in events.jsonl)");
  resume_cmd->add_option("--hours", resume_changes.hours, "a new wall-time budget in hours (0: none; recorded in events.jsonl)");

  ev::EvalOptions eval;
  long long eval_seed = 1;
  long long eval_steps = 0;
  std::string muscles = "on";
  bool as_json = false;
  CLI::App* eval_cmd = app.add_subcommand("eval", "evaluate one genome");
  eval_cmd->add_option("bundle", eval.bundle, "bundle folder")->required();
  auto* genome_opt = eval_cmd->add_option("--genome", eval.genome, "genome JSON (e.g. RUN/best.json)");
  eval_cmd->add_option("--seed", eval_seed, "seed of a random genome (without --genome)")->capture_default_str()
      ->check(CLI::Range(0LL, 1LL << 53))
      ->excludes(genome_opt);
  eval_cmd->add_option("--density", eval.density, "density name (default: the bundle's first)");
  eval_cmd->add_option("--config", eval.config, "simulation settings from an experiment JSON or RUN/config.json");
  auto* eval_steps_opt = eval_cmd->add_option("--steps", eval_steps, "simulation steps");
  eval_cmd->add_option("--muscles", muscles, "on|off")->capture_default_str()->check(CLI::IsMember({"on", "off"}));
  eval_cmd->add_flag("--json", as_json, "print JSON");

  ev::TransferOptions transfer;
  std::string transfer_seeds = "1-24";
  long long transfer_steps = 0;
  bool transfer_json = false;
  CLI::App* transfer_cmd =
      app.add_subcommand("transfer", "rank genomes on several densities against a reference density, beside the chaos of a nudged start");
  transfer_cmd->add_option("bundle", transfer.bundle, "bundle folder")->required();
  transfer_cmd->add_option("--seeds", transfer_seeds, "random genomes as eval --seed draws them: 1-24, 1,3,7-9 or none")
      ->capture_default_str();
  transfer_cmd->add_option("--genome", transfer.genomes, "genome JSON files (e.g. RUN/best.json), after the seeds");
  transfer_cmd->add_option("--densities", transfer.densities, "densities to measure (default: all of the bundle's)")
      ->delimiter(',');
  transfer_cmd->add_option("--reference", transfer.reference, "density to compare against (default: the last listed)");
  transfer_cmd->add_option("--config", transfer.config, "simulation settings from an experiment JSON or RUN/config.json");
  auto* transfer_steps_opt =
      transfer_cmd->add_option("--steps", transfer_steps, "simulation steps (overrides the config's)");
  transfer_cmd->add_option("--nudge", transfer.nudge, "m, start shift along x of the chaos runs (0: an unshifted repeat)")
      ->capture_default_str();
  add_threads_option(transfer_cmd, transfer.threads);
  transfer_cmd->add_option("-o,--out", transfer.out,
                           "per-evaluation CSV to write; OUT.checkpoint keeps every evaluation, which a run with the same settings reuses");
  transfer_cmd->add_flag("--json", transfer_json, "print JSON instead of a markdown table");

  ev::FidelityOptions fidelity;
  std::string fidelity_config;
  bool fidelity_json = false;
  CLI::App* fidelity_cmd = app.add_subcommand(
      "fidelity", "compare a bundle's densities: volume, settled height, each muscle fired alone on the ground and free, vibration modes");
  fidelity_cmd->add_option("bundle", fidelity.bundle, "bundle folder")->required();
  fidelity_cmd->add_option("--densities", fidelity.densities, "densities to compare (default: all of the bundle's)")
      ->delimiter(',');
  fidelity_cmd->add_option("--reference", fidelity.reference, "density the volume and height are compared with (default: the last)");
  fidelity_cmd->add_option("--config", fidelity_config, "simulation settings from an experiment JSON or RUN/config.json");
  fidelity_cmd->add_option("--settle-steps", fidelity.settle_steps, "steps on the ground with muscles off")->capture_default_str();
  fidelity_cmd->add_option("--fire-steps", fidelity.fire_steps, "steps each muscle pulls alone")->capture_default_str();
  fidelity_cmd->add_option("--modes", fidelity.modes, "lowest vibration modes of the free body to compare (0: none)")
      ->capture_default_str();
  for (const ev::MaterialProperty& p : ev::kMaterialProperties) {  // --shear-modulus, ...: every simulation's material
    std::string flag = std::string("--") + p.name;
    std::replace(flag.begin(), flag.end(), '_', '-');
    fidelity_cmd->add_option(flag, fidelity.material.*p.member, std::string(p.unit) + (*p.unit ? ", " : "") + p.description)
        ->capture_default_str();
  }
  fidelity_cmd->add_flag("--json", fidelity_json, "print JSON instead of markdown tables");

  ev::ReplayRequest replay;
  CLI::App* replay_cmd = app.add_subcommand("replay", "simulate a genome again and render frames, an MP4 and a filmstrip");
  replay_cmd->add_option("source", replay.source, "run folder (its best genome) or genome JSON")->required();
  replay_cmd->add_option("bundle", replay.bundle, "bundle folder (default with a run folder or a genome of one: the run's bundle)");
  replay_cmd->add_option("--density", replay.density, "density (default: the genome's, else the bundle's first)");
  replay_cmd->add_option("--config", replay.config, "settings: experiment JSON or RUN/config.json (default: the run's)");
  replay_cmd->add_option("--steps", replay.steps, "simulation steps (default: the settings')");
  replay_cmd->add_option("-o,--out", replay.options.out_dir, "output folder (default with a run folder: RUN/replay)");
  replay_cmd->add_option("--fps", replay.options.fps, "video frames per simulated second (at most 1 / dt)")->capture_default_str();
  // Frame size: checked by replay() (16 to 4096 pixels each way).
  replay_cmd->add_option("--width", replay.options.width, "frame width in pixels")->capture_default_str();
  replay_cmd->add_option("--height", replay.options.height, "frame height in pixels")->capture_default_str();
  replay_cmd->add_option("--view", replay.options.view, "side, top, front or iso")->capture_default_str()
      ->check(CLI::IsMember({"side", "top", "front", "iso"}));
  bool no_mp4 = false, no_frames = false;
  replay_cmd->add_flag("--no-mp4", no_mp4, "no video (frames, if kept, and the filmstrip only)");
  replay_cmd->add_flag("--no-frames", no_frames, "do not keep the PNG frames (the video is encoded from a temporary copy)");
  replay_cmd->add_flag("--vtk", replay.options.vtk,
                       "also write a ParaView time series: replay.pvd and vtk/*.vtu (velocity, strain, muscle activation)");

  std::vector<std::string> plot_runs;
  ev::PlotOptions plot;
  CLI::App* plot_cmd = app.add_subcommand("plot", "plot best and mean fitness of one or more runs");
  plot_cmd->add_option("runs", plot_runs, "run folders")->required();
  plot_cmd->add_option("-o,--out", plot.out, "figure file: .png, .svg or .pdf")->required();
  plot_cmd->add_option("--label", plot.labels, "legend label per run (default: folder names)");
  plot_cmd->add_option("--title", plot.title, "figure title");
  plot_cmd->add_option("--width", plot.width, "width in pixels")->capture_default_str()->check(CLI::Range(200, 8000));
  plot_cmd->add_option("--height", plot.height, "height in pixels")->capture_default_str()->check(CLI::Range(200, 8000));

  std::string report_run, report_bundle, report_out;
  ev::ReportOptions report;
  CLI::App* report_cmd = app.add_subcommand("report", "write one self-contained HTML page about a run");
  report_cmd->add_option("run", report_run, "run folder")->required();
  report_cmd->add_option("--bundle", report_bundle, "bundle folder (default: the run's bundle)");
  report_cmd->add_option("--replay", report.replay_dir, "replay folder (default: RUN/replay)");
  report_cmd->add_option("-o,--out", report_out, "HTML file")->required();

  ev::TableOptions table;
  long long table_steps = 0;
  bool print_plan = false;
  CLI::App* table_cmd = app.add_subcommand("experiment", "run (or continue) an experiment table: configurations x seeds");
  table_cmd->add_option("table", table.spec, "table spec (softgait-table JSON)")->required();
  table_cmd->add_option("-o,--out", table.out, "table folder (new, empty, or this table's to continue it)");
  table_cmd->add_option("--bundle", table.bundle, "bundle folder (default: the spec's \"bundle\")");
  add_threads_option(table_cmd, table.threads);
  auto* table_steps_opt =
      table_cmd->add_option("--steps", table_steps, "simulation steps (overrides the base experiment's)");
  table_cmd->add_flag("--print-plan", print_plan, "print the resolved runs as JSON and exit");
  bool list_runs = false;
  table_cmd->add_flag("--list-runs", list_runs, "print one line per run (number, name, configuration, seed) and exit");
  table_cmd->add_option("--run", table.only_run,
                        "run only this run (1-based, see --list-runs) and write no table: one task of a job array");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string what = e.what();
    for (char& c : what) if (c == '\n') c = ' ';
    // Under mpirun every rank parses the same arguments: rank 0 alone reports, and its status is the
    // job's; a worker exiting non-zero first would make mpirun kill rank 0 before its line is out.
    if (ev::is_mpi_worker()) return 0;
    std::fprintf(stderr, "softgait-evolve: %s\n", what.c_str());
    return 2;
  }

  try {
    // srun -n 4 without an MPI plugin would start four runs writing one folder.
    if (const std::string e = ev::mpi_launch_error(); !e.empty()) throw softgait::Error(e);
    if (run_cmd->parsed()) {
      if (*seed_opt) run.overrides.seed = seed;
      if (*gen_opt) run.overrides.generations = generations;
      if (*hours_opt) run.overrides.hours = hours;
      if (*steps_opt) run.overrides.steps = steps;
      if (print_config) {
        std::cout << ev::format_experiment(ev::resolve_settings(run));
        return 0;
      }
      if (run.out.empty()) throw softgait::Error("-o: a run folder is required");
      // Under mpirun, ranks 1..N-1 evaluate for rank 0 (docs/evolution.md, "Parallel evaluation").
      if (ev::is_mpi_worker()) return ev::serve_mpi_worker() ? 0 : 1;
      run.progress = print_progress;
      const std::string continue_with = "softgait-evolve resume " + run.out;
      handle_stop_signals(run.out, continue_with);
      const ev::RunSummary s = ev::start_run(run);
      if (s.stopped_by) return report_stop(run.out, s.stopped_by, s.next_generation, continue_with);
      std::fprintf(stderr, "softgait-evolve: %s: %lld generations, best %.6g on %s\n", run.out.c_str(),
                   s.next_generation, s.best.fitness, s.best.density.c_str());
    } else if (resume_cmd->parsed()) {
      if (ev::is_mpi_worker()) return ev::serve_mpi_worker() ? 0 : 1;
      const std::string continue_with = "softgait-evolve resume " + resume_dir;
      handle_stop_signals(resume_dir, continue_with);
      const ev::RunSummary s = ev::resume_run(
          resume_dir, resume_threads, print_progress, -1,
          [](const std::string& w) { std::fprintf(stderr, "softgait-evolve: warning: %s\n", w.c_str()); }, resume_changes);
      if (s.stopped_by) return report_stop(resume_dir, s.stopped_by, s.next_generation, continue_with);
      std::fprintf(stderr, "softgait-evolve: %s: %lld generations, best %.6g on %s\n", resume_dir.c_str(),
                   s.next_generation, s.best.fitness, s.best.density.c_str());
    } else if (eval_cmd->parsed()) {
      eval.seed = static_cast<std::uint64_t>(eval_seed);
      if (*eval_steps_opt) eval.steps = eval_steps;
      eval.muscles = muscles == "on";
      std::cout << ev::format_eval_report(ev::evaluate_genome(eval), as_json);
    } else if (fidelity_cmd->parsed()) {
      if (!fidelity_config.empty()) fidelity.sim = ev::read_settings_file(fidelity_config).sim;
      fidelity.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
      const ev::FidelityReport r = ev::measure_fidelity(fidelity);
      std::cout << (fidelity_json ? ev::format_fidelity_json(r) : ev::format_fidelity(r));
    } else if (transfer_cmd->parsed()) {
      if (ev::mpi_launch_size() > 1) throw softgait::Error("transfer: runs on --threads, not under mpirun");
      transfer.seeds = ev::parse_seed_list(transfer_seeds);
      if (*transfer_steps_opt) transfer.steps = transfer_steps;
      transfer.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
      std::cout << ev::format_transfer_report(ev::run_transfer(transfer), transfer_json);
      if (!transfer.out.empty()) std::fprintf(stderr, "wrote %s\n", transfer.out.c_str());
    } else if (replay_cmd->parsed()) {
      replay.options.mp4 = !no_mp4;
      replay.options.frames = !no_frames;
      replay.options.progress = [](const std::string& line) { std::fprintf(stderr, "replay: %s\n", line.c_str()); };
      const ev::ReplayResult r = ev::replay_genome(replay);
      std::printf("replay: %s, distance %.4g m, %zu frames\n", ev::to_string(r.sim.status).c_str(),
                  r.sim.distance, r.frame_steps.size());
      for (const std::string& f : {r.mp4_path, r.filmstrip_path, r.frames_dir, r.pvd_path})
        if (!f.empty()) std::printf("wrote %s\n", f.c_str());
    } else if (plot_cmd->parsed()) {
      ev::plot_runs(plot_runs, plot);
      std::printf("wrote %s\n", plot.out.c_str());
    } else if (table_cmd->parsed()) {
      if (*table_steps_opt) table.steps = table_steps;
      return experiment_command(table, print_plan, list_runs);
    } else if (report_cmd->parsed()) {
      if (report_bundle.empty()) report_bundle = ev::RunFolder(report_run).config().bundle;
      ev::write_report(report_run, report_bundle, report_out, report);
      std::printf("wrote %s\n", report_out.c_str());
    }
  } catch (const std::exception& e) {
    std::string what = e.what();
    for (char& c : what) if (c == '\n') c = ' ';
    if (ev::is_mpi_worker()) return 0;  // rank 0 reports the same error (see above)
    std::fprintf(stderr, "softgait-evolve: %s\n", what.c_str());
    return 1;
  }
  return 0;
}
