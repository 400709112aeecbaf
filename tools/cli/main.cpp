// softgait-author: parses arguments, calls one library function, prints its report.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>

#include "softgait/author/pipeline.h"
#include "softgait/bundle.h"
#include "softgait/author/previews.h"
#include "softgait/author/spec.h"
#include "softgait/error.h"
#include "softgait/version.h"

using namespace softgait;
using namespace softgait::author;

namespace {

std::vector<DensitySpec> parse_densities(const std::string& text) {
  // "low=100,med=1000" or "100,1000" (named d0, d1, ...).
  std::vector<DensitySpec> out;
  size_t start = 0;
  while (start <= text.size()) {
    size_t end = text.find(',', start);
    if (end == std::string::npos) end = text.size();
    std::string item = text.substr(start, end - start);
    DensitySpec d;
    size_t eq = item.find('=');
    std::string count = eq == std::string::npos ? item : item.substr(eq + 1);
    d.name = eq == std::string::npos ? "d" + std::to_string(out.size()) : item.substr(0, eq);
    try {
      size_t used = 0;
      d.target_vertices = std::stoi(count, &used);
      if (used != count.size()) throw std::invalid_argument(count);
    } catch (const std::exception&) {
      throw Error("--densities: \"" + item + "\" is not NAME=COUNT or COUNT");
    }
    if (d.target_vertices < 8 || d.target_vertices > 200000)
      throw Error("--densities: \"" + item + "\": expected a vertex count in [8, 200000]");
    if (!out.empty() && d.target_vertices <= out.back().target_vertices)
      throw Error("--densities: counts must increase from coarse to fine");
    if (!is_valid_density_name(d.name))
      throw Error("--densities: \"" + d.name + "\" is not a density name (expected [a-z0-9_-]+, at most 32 characters)");
    for (const DensitySpec& o : out)
      if (o.name == d.name) throw Error("--densities: \"" + d.name + "\" named twice (expected one name per density)");
    out.push_back(d);
    start = end + 1;
  }
  return out;
}

}  // namespace

// Declares each subcommand's options beside the variables they fill (CLI11 binds options by
// reference, so they live here) and hands the parsed command to the library: a table of options
// more than logic, long by nature.
int main(int argc, char** argv) {
  CLI::App app{"softgait-author: turn a surface model into a softgait bundle (tet meshes at several densities, "
               "muscles, previews)"};
  app.set_version_flag("--version", softgait::version_line("softgait-author"));
  app.require_subcommand(1);
  std::string spec_path, out, model, densities, bundle, density, view = "iso", format, calibration, elasticity,
      mesh_symmetry = "auto";
  int width = 800, height = 600;
  bool json = false, no_previews = false, accept_shape = false;
  const char* const accept_help =
      "Write densities that stray from the model's shape beyond the tolerance (volume within 3%, Hausdorff "
      "distance within 3% of the bounding-box diagonal; a spec's \"shape_tolerance\" sets them) instead of failing";
  char within[32];
  std::snprintf(within, sizeof within, "%g%%", 100 * kSymmetricModel);
  const std::string symmetry_help =
      "mirror: mesh the half of the model beside its symmetry plane and its mirror image, so every density is its "
      "own mirror image; whole: mesh the whole model; auto: mirror when the model is its own mirror image (within " +
      std::string(within) + " of its bounding-box diagonal)";

  // --repair and its parameters, and the meshing time limit, for build and tetra.
  std::string repair_mode = "fix";
  RepairOptions repair;
  double max_mesh_seconds = BuildOptions{}.max_mesh_seconds;
  auto add_model_options = [&](CLI::App* cmd) {
    cmd->add_option("--repair", repair_mode,
                    "A model that does not bound a volume: off refuses it; fix makes minimal repairs (merge "
                    "duplicates, drop degenerate faces, split non-manifold vertices, stitch borders, fill holes, "
                    "orient), leaving a sound model as it is; wrap puts CGAL's 3D alpha wrap around any model")
        ->check(CLI::IsMember({"off", "fix", "wrap"}))
        ->capture_default_str();
    cmd->add_option("--max-hole-edges", repair.max_hole_edges, "fix: fill holes with at most this many boundary edges")
        ->capture_default_str()->check(CLI::Range(3, 1000000));
    cmd->add_option("--wrap-alpha", repair.wrap_alpha,
                    "wrap: the ball that may not pass through the wrap, as a fraction of the bounding-box diagonal")
        ->capture_default_str()->check(CLI::Range(1e-4, 1.0));
    cmd->add_option("--wrap-offset", repair.wrap_offset,
                    "wrap: the wrap's distance from the model, as a fraction of the bounding-box diagonal")
        ->capture_default_str()->check(CLI::Range(1e-5, 1.0));
    cmd->add_option("--max-repair-deviation", repair.max_deviation,
                    "the most a repair may move the surface (two-sided Hausdorff distance / bounding-box diagonal; "
                    "default 0.01 for fix, 0.05 for wrap)")
        ->check(CLI::Range(0.0, 1.0));
    cmd->add_option("--max-repair-seconds", repair.max_seconds,
                    "Wall time for the repair (CGAL's repairs and wrap run in a child process, stopped after it)")
        ->capture_default_str()->check(CLI::Range(1.0, 1e6));
    cmd->add_option("--max-mesh-seconds", max_mesh_seconds,
                    "Wall time for meshing every density (CGAL's mesher runs in a child process, stopped after it)")
        ->capture_default_str()->check(CLI::Range(1.0, 1e6));
  };

  auto* build = app.add_subcommand("build", "Run the whole pipeline from a spec: import, mesh every density, "
                                            "place and mirror muscles, render previews, write the bundle");
  build->add_option("spec", spec_path, "Authoring spec (JSON, see docs/authoring.md)")->required();
  build->add_option("-o,--output", out, "Bundle folder to write")->required();
  build->add_flag("--no-previews", no_previews, "Skip rendering previews/");
  build->add_option("--calibration", calibration,
                    "Muscle strength calibration, overriding the spec's muscles.calibration: nonlinear or linear "
                    "(the linear-elastic match alone: for a body whose nonlinear solve does not converge, or to rebuild "
                    "a bundle calibrated so)")
      ->check(CLI::IsMember({"nonlinear", "linear"}));
  const char* const elasticity_help =
      "Elastic formulation the muscles are calibrated for, overriding the spec's muscles.elasticity: tet or nodal "
      "(the evolver's experiment key elasticity must match it)";
  build->add_option("--elasticity", elasticity, elasticity_help)->check(CLI::IsMember({"tet", "nodal"}));
  double match_strength = 0;
  build->add_option("--match-strength", match_strength,
                    "Muscle strength of the nonlinear calibration's match, overriding the spec's muscles.match_strength")
      ->check(CLI::Range(1e-6, 10.0));
  build->add_flag("--accept-shape", accept_shape, accept_help);
  build->add_option("--mesh-symmetry", mesh_symmetry, symmetry_help)
      ->check(CLI::IsMember({"auto", "mirror", "whole"}))
      ->capture_default_str();
  build->add_flag("--json", json, "Print the report as JSON");
  add_model_options(build);

  auto* tetra = app.add_subcommand("tetra", "Mesh any model file into a bundle without muscles");
  tetra->add_option("model", model, "Surface model (.obj, .off, .stl, .ply, ...)")->required();
  tetra->add_option("-o,--output", out, "Bundle folder to write")->required();
  tetra->add_option("--densities", densities,
                    "Comma-separated NAME=VERTICES targets (default low=100,medlow=300,med=1000,high=3000,max=10000)");
  tetra->add_flag("--no-previews", no_previews, "Skip rendering previews/");
  tetra->add_flag("--accept-shape", accept_shape, accept_help);
  add_model_options(tetra);
  tetra->add_option("--mesh-symmetry", mesh_symmetry, symmetry_help)
      ->check(CLI::IsMember({"auto", "mirror", "whole"}))
      ->capture_default_str();
  tetra->add_flag("--json", json, "Print the report as JSON");

  auto* muscles = app.add_subcommand("muscles", "(Re)place the spec's muscles on every density of a bundle");
  muscles->add_option("bundle", bundle, "Bundle folder (rewritten in place, atomically)")->required();
  muscles->add_option("spec", spec_path, "Spec with a \"muscles\" section")->required();
  muscles->add_flag("--no-previews", no_previews, "Skip rendering previews/");
  muscles->add_option("--calibration", calibration, "As for build")->check(CLI::IsMember({"nonlinear", "linear"}));
  muscles->add_option("--elasticity", elasticity, "As for build")->check(CLI::IsMember({"tet", "nodal"}));
  muscles->add_option("--match-strength", match_strength, "As for build")->check(CLI::Range(1e-6, 10.0));
  muscles->add_flag("--json", json, "Print the report as JSON");

  auto* preview = app.add_subcommand("preview", "Render a density (or, without --density, a contact sheet of all)");
  preview->add_option("bundle", bundle, "Bundle folder")->required();
  preview->add_option("--density", density, "Density to show (default: a contact sheet of every density)");
  preview->add_option("--view", view, "side, top, front or iso")->capture_default_str()->check(CLI::IsMember({"side", "top", "front", "iso"}));
  preview->add_option("--width", width, "Image width in pixels")->capture_default_str()->check(CLI::Range(16, 4096));
  preview->add_option("--height", height, "Image height in pixels")->capture_default_str()->check(CLI::Range(16, 4096));
  preview->add_option("-o,--output", out, "PNG file to write")->required();

  auto* info = app.add_subcommand("info", "Densities of a bundle: counts, min dihedral angle, volume, shape against the model, muscle snap errors");
  info->add_option("bundle", bundle, "Bundle folder")->required();
  info->add_flag("--json", json, "Print as JSON");

  auto* exp = app.add_subcommand("export", "Export one density for other tools (ParaView: vtk; TetGen: tetgen)");
  exp->add_option("bundle", bundle, "Bundle folder")->required();
  exp->add_option("--density", density, "Density to export")->required();
  exp->add_option("--format", format, "vtk or tetgen")->required()->check(CLI::IsMember({"vtk", "tetgen"}));
  exp->add_option("-o,--output", out, "Output file (vtk) or base name for .node/.ele (tetgen)")->required();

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
    std::cerr << "softgait-author: " << what << " (see --help)\n";
    return 2;
  }

  try {
    BuildOptions options;
    options.previews = !no_previews;
    options.accept_shape = accept_shape;
    options.repair = repair;
    options.max_mesh_seconds = max_mesh_seconds;
    repair_mode_named(repair_mode, &options.repair.mode);
    options.progress = [](const std::string& line) { std::cerr << "softgait-author: " << line << "\n"; };
    options.mesh_symmetry = mesh_symmetry == "mirror"  ? BuildOptions::MeshSymmetry::Mirror
                            : mesh_symmetry == "whole" ? BuildOptions::MeshSymmetry::Whole
                                                       : BuildOptions::MeshSymmetry::Auto;
    BuildReport report;
    auto spec = [&] {
      AuthorSpec s = read_author_spec(spec_path);
      if (!calibration.empty()) s.muscles.calibration = *calibration_method(calibration);  // checked by CLI11 above
      if (!elasticity.empty()) s.muscles.elasticity = *elasticity_named(elasticity);
      if (match_strength > 0) s.muscles.match_strength = match_strength;
      return s;
    };
    if (*build) {
      report = build_bundle(spec(), spec_path, out, options);
    } else if (*tetra) {
      report = tetra_bundle(model, densities.empty() ? default_densities() : parse_densities(densities), out, options);
    } else if (*muscles) {
      report = place_bundle_muscles(bundle, spec(), spec_path, options);
    } else if (*info) {
      report = bundle_info(bundle);
    } else if (*preview) {
      Bundle b = read_bundle(bundle);
      if (density.empty())
        write_contact_sheet(b.densities, view, width, height, out);
      else
        write_density_preview(b.density(density), view, width, height, out);
      std::cout << "wrote " << out << "\n";
      return 0;
    } else if (*exp) {
      for (const std::string& f : export_density(bundle, density, format, out)) std::cout << "wrote " << f << "\n";
      return 0;
    }
    std::cout << (json ? format_report_json(report) : format_report(report));
    return 0;
  } catch (const Error& e) {
    std::cerr << "softgait-author: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "softgait-author: internal error: " << e.what() << "\n";
    return 3;
  }
}
