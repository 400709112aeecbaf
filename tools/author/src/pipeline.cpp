#include "softgait/author/pipeline.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <filesystem>

#include "isolated.h"
#include "softgait/author/import.h"
#include "softgait/author/calibration.h"
#include "softgait/author/mirror.h"
#include "softgait/author/muscles.h"
#include "softgait/author/previews.h"
#include "softgait/author/shape.h"
#include "softgait/bundle_json.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/formats.h"
#include "softgait/json_reader.h"
#include "softgait/parallel.h"

namespace softgait::author {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

DensityReport describe(const Density& d) {
  DensityReport r;
  r.name = d.name;
  r.vertices = static_cast<long long>(d.tet.vertices.size());
  r.tets = static_cast<long long>(d.tet.tets.size());
  r.surface_faces = static_cast<long long>(d.surface.faces.size());
  r.muscles = static_cast<long long>(d.muscles.size());
  r.min_dihedral_deg = min_dihedral_angle_deg(d.tet);
  r.volume = volume(d.tet);
  if (d.shape) {
    r.volume_ratio = d.shape->volume_ratio;
    r.hausdorff_ratio = d.shape->hausdorff_ratio;
  }
  std::vector<double> errors = snap_errors(d.muscles, d.tet);
  for (double e : errors) {
    r.max_snap_error = std::max(r.max_snap_error, e);
    r.mean_snap_error += e / static_cast<double>(errors.size());
  }
  return r;
}

void say(const BuildOptions& options, const std::string& line) {
  if (options.progress) options.progress(line);
}

// The model as options.repair leaves it, and what was done to it (none: used as read).
SurfaceMesh imported(const std::string& model, const BuildOptions& options, std::optional<ModelRepair>& repair) {
  RepairReport r;
  SurfaceMesh surface = import_model(model, ImportLimits{}, options.repair, &r);
  if (r.changed()) {
    repair = ModelRepair{r.mode, r.actions, r.hausdorff_ratio, r.volume_change};
    for (const std::string& a : r.actions) say(options, "repair " + r.mode + ": " + a);
  }
  return surface;
}

// Previews inside the bundle: one per density and view, and a contact sheet per view.
std::function<void(const std::string&)> preview_writer(const std::vector<Density>& densities, const PreviewSpec& spec,
                                                        bool enabled, std::vector<std::string>* written) {
  if (!enabled) return {};
  return [&densities, spec, written](const std::string& dir) {
    fs::create_directories(fs::path(dir) / "previews");
    // One view per thread (each image its own OSMesa context and file; the list in view order).
    std::vector<std::vector<std::string>> names(spec.views.size());
    parallel_for(spec.views.size(), 0, [&](size_t v) {
      const std::string& view = spec.views[v];
      for (const Density& d : densities) {
        std::string name = "previews/" + d.name + "-" + view + ".png";
        write_density_preview(d, view, spec.width, spec.height, (fs::path(dir) / name).string());
        names[v].push_back(name);
      }
      std::string sheet = "previews/contact-sheet-" + view + ".png";
      write_contact_sheet(densities, view, spec.width / 2, spec.height / 2, (fs::path(dir) / sheet).string());
      names[v].push_back(sheet);
    });
    for (const auto& view : names) written->insert(written->end(), view.begin(), view.end());
  };
}

// How a model was meshed (BuildOptions::mesh_symmetry).
struct MeshChoice {
  bool mirrored = false;
  double asymmetry = -1;  ///< BuildReport::model_asymmetry
};

// Whether to mirror the mesh of `surface` across `plane` under `mode`.
MeshChoice choose_mirror(const SurfaceMesh& surface, const Plane& plane, BuildOptions::MeshSymmetry mode) {
  MeshChoice c;
  if (mode == BuildOptions::MeshSymmetry::Whole) return c;
  SurfaceMesh image = surface;
  for (Vec3& p : image.vertices) p = plane.reflect(p);
  for (auto& f : image.faces) std::swap(f[1], f[2]);
  c.asymmetry = measure_shape(surface, image).hausdorff_ratio;
  c.mirrored = mode == BuildOptions::MeshSymmetry::Mirror || c.asymmetry <= kSymmetricModel;
  return c;
}

// Mesh every density of `surface` (coarse to fine, sharing one size search) and measure its shape;
// fills the reports and `choice`. Mirrored (choose_mirror), each density is the mesh of the half on
// the negative side of `plane` and its mirror image (mirror.h, MeshQuality::mirror_plane). A
// density outside `tolerance` is an error naming `where` and `how_to_accept` it, unless `accept`.
std::vector<Density> mesh_densities(const SurfaceMesh& surface, const Plane& plane, const BuildOptions& options,
                                    const std::vector<DensitySpec>& specs, const ShapeTolerance& tolerance,
                                    const std::string& where, const std::string& how_to_accept,
                                    std::vector<TargetReport>* reports, MeshChoice& choice) {
  const bool accept = options.accept_shape;
  choice = choose_mirror(surface, plane, options.mesh_symmetry);
  SurfaceMesh half;
  MeshQuality quality;
  if (choice.mirrored) {
    try {
      half = half_surface(surface, plane);
    } catch (const Error& e) {
      throw Error(where, 0, std::string("symmetry_plane: ") + e.what() + " (mesh it whole with --mesh-symmetry whole)");
    }
    quality.mirror_plane = plane;
  }
  // In a child process (isolated.h): its Error comes back as it is, a crash as an error naming the model.
  const isolated::Task task{where, "CGAL", "meshing it", " (expected a model CGAL's mesher handles)",
                            options.max_mesh_seconds};
  const std::string reply = isolated::run(task, [&] {
    std::vector<TargetReport> found;
    std::vector<TetMesh> meshes;
    try {
      meshes = tetrahedralize_densities(choice.mirrored ? half : surface, specs, quality, TargetOptions{}, &found);
    } catch (const Error& e) {
      throw Error(where, 0, std::string(choice.mirrored ? "mirrored: " : "") + e.what());
    }
    isolated::Writer out;
    out.put(found);
    for (const TetMesh& m : meshes) out.put(m);
    return std::move(out).bytes();
  });
  isolated::Reader in(reply);
  std::vector<TargetReport> found;
  std::vector<TetMesh> meshes(specs.size());
  bool ok = in.get(found) && found.size() == specs.size();
  for (TetMesh& m : meshes) ok = ok && in.get(m);
  if (!ok || !in.done()) throw Error(where, 0, "the mesher sent a malformed result" + task.expected);
  if (reports) *reports = found;
  // Each density's shape on its own thread (a Hausdorff distance samples the whole model, whatever
  // the density); the first density that fails, in order, is the error.
  std::vector<Density> out(meshes.size());
  parallel_for(meshes.size(), 0, [&](size_t i) {
    Density& d = out[i];
    d.name = specs[i].name;
    d.tet = std::move(meshes[i]);
    d.surface = checked_boundary(d.tet, d.name);
    d.shape = measure_shape(surface, d.surface);
    const std::string violation = shape_violation(*d.shape, tolerance);
    if (!violation.empty() && !accept)
      throw Error(where, 0, "density \"" + d.name + "\" strays from the model's shape: " + violation + " (" +
                                how_to_accept + ")");
  });
  for (size_t i = 1; i < out.size(); ++i)
    if (out[i].tet.vertices.size() <= out[i - 1].tet.vertices.size())
      throw Error("density \"" + out[i].name + "\" has no more vertices than \"" + out[i - 1].name +
                  "\": the densities' targets are too close together for this model");
  return out;
}

// Resolve and snap the spec's muscles onto every density, and calibrate them (recorded in
// `manifest`). Mirrors are cast onto the finest density's surface, so `build` and a later
// `muscles` on the same bundle place identical muscles.
int place_muscles(std::vector<Density>& densities, const AuthorSpec& spec, const Plane& plane,
                  const std::string& spec_file, Manifest& manifest, const BuildOptions& options) {
  say(options, "placing and mirroring the muscles");
  std::vector<const Density*> refs;
  for (const Density& d : densities) refs.push_back(&d);
  std::vector<ResolvedMuscle> muscles =
      resolve_muscles(spec.muscles, densities.back().surface, plane, refs, spec_file, manifest.mirrored_mesh);
  for (Density& d : densities) d.muscles = snap_muscles(muscles, d.tet, spec.muscles.surface_only, d.name);
  say(options, "calibrating muscle strengths on " + std::to_string(densities.size()) + " densities");
  try {
    // On meshes that are their own mirror images (mirrored across `plane`), the calibration
    // splits their solves by symmetry and gives mirrored muscles their originals' scales.
    manifest.calibration = calibrate_muscles(densities, 0, spec.muscles.calibration, spec.muscles.elasticity,
                                             spec.muscles.match_strength,
                                             manifest.mirrored_mesh ? std::optional<Plane>(plane) : std::nullopt);
  } catch (const Error& e) {
    throw Error(spec_file, 0, std::string("muscles: ") + e.what());  // the spec's muscles are what failed
  }
  return static_cast<int>(muscles.size());
}

// `keep_previews`: a bundle rewritten in place without new previews keeps its old previews/.
BuildReport finish(const std::string& out_dir, const Manifest& manifest, std::vector<Density>& densities,
                   const std::vector<TargetReport>& meshing, const PreviewSpec& previews,
                   const BuildOptions& options, Clock::time_point t0, bool keep_previews = false) {
  BuildReport report;
  report.bundle = out_dir;
  report.symmetry = manifest.symmetry;
  report.mirrored_mesh = manifest.mirrored_mesh;
  std::function<void(const std::string&)> extra = preview_writer(densities, previews, options.previews, &report.previews);
  std::error_code ec;
  const fs::path old_previews = fs::path(out_dir) / "previews";
  if (!options.previews && keep_previews && fs::is_directory(old_previews, ec)) {
    extra = [&](const std::string& tmp) {
      fs::copy(old_previews, fs::path(tmp) / "previews", fs::copy_options::recursive);
      report.kept_previews = static_cast<int>(std::distance(fs::directory_iterator(old_previews), fs::directory_iterator()));
    };
  }
  say(options, options.previews && previews.views.size() ? "rendering previews and writing " + out_dir : "writing " + out_dir);
  write_bundle(out_dir, manifest, densities, extra);
  for (size_t i = 0; i < densities.size(); ++i) {
    DensityReport r = describe(densities[i]);
    if (i < meshing.size()) {
      r.target_vertices = meshing[i].target_vertices;
      r.seconds = meshing[i].seconds;
    }
    report.densities.push_back(r);
  }
  report.muscles = densities.empty() ? 0 : static_cast<int>(densities.front().muscles.size());
  report.calibration = manifest.calibration;
  report.repair = manifest.repair;
  report.seconds = since(t0);
  return report;
}

Manifest make_manifest(const std::string& model_path, const Plane& plane) {
  Manifest m;
  m.model_name = fs::path(model_path).filename().string();
  m.source_hash = content_hash(read_file(model_path, ImportLimits{}.max_file_bytes));
  m.symmetry = plane;
  return m;
}

}  // namespace

BuildReport build_bundle(const AuthorSpec& spec, const std::string& spec_file, const std::string& out_dir,
                         const BuildOptions& options) {
  const auto t0 = Clock::now();
  if (spec.model.empty()) throw Error(spec_file, 0, "model: missing (the model file to build from)");
  std::optional<ModelRepair> repair;
  SurfaceMesh surface = imported(spec.model, options, repair);
  const Plane plane = spec.symmetry ? *spec.symmetry : find_symmetry_plane(surface);
  std::vector<TargetReport> meshing;
  MeshChoice choice;
  say(options, "meshing " + std::to_string(spec.densities.size()) + " densities and measuring their shape");
  std::vector<Density> densities = mesh_densities(
      surface, plane, options, spec.densities, spec.shape_tolerance, spec_file,
      "accept it with --accept-shape or a wider \"shape_tolerance\" in the spec", &meshing, choice);
  Manifest manifest = make_manifest(spec.model, plane);
  manifest.mirrored_mesh = choice.mirrored;
  manifest.repair = repair;
  place_muscles(densities, spec, plane, spec_file, manifest, options);
  BuildReport report = finish(out_dir, manifest, densities, meshing, spec.previews, options, t0);
  report.symmetry_found = !spec.symmetry;
  report.model_asymmetry = choice.asymmetry;
  return report;
}

BuildReport tetra_bundle(const std::string& model, const std::vector<DensitySpec>& specs, const std::string& out_dir,
                         const BuildOptions& options) {
  const auto t0 = Clock::now();
  std::optional<ModelRepair> repair;
  SurfaceMesh surface = imported(model, options, repair);
  const Plane plane = find_symmetry_plane(surface);
  std::vector<TargetReport> meshing;
  MeshChoice choice;
  say(options, "meshing " + std::to_string(specs.size()) + " densities and measuring their shape");
  std::vector<Density> densities = mesh_densities(surface, plane, options, specs, ShapeTolerance{}, model,
                                                  "accept it with --accept-shape",
                                                  &meshing, choice);
  Manifest manifest = make_manifest(model, plane);
  manifest.mirrored_mesh = choice.mirrored;
  manifest.repair = repair;
  BuildReport report = finish(out_dir, manifest, densities, meshing, PreviewSpec{}, options, t0);
  report.symmetry_found = true;
  report.model_asymmetry = choice.asymmetry;
  return report;
}

BuildReport place_bundle_muscles(const std::string& bundle_dir, const AuthorSpec& spec, const std::string& spec_file,
                                 const BuildOptions& options) {
  const auto t0 = Clock::now();
  Bundle bundle = read_bundle(bundle_dir);
  const Plane plane = spec.symmetry ? *spec.symmetry : bundle.manifest.symmetry;
  if (bundle.manifest.mirrored_mesh && !(plane == bundle.manifest.symmetry))
    throw Error(spec_file, 0, "symmetry_plane: differs from the plane the bundle's meshes are mirrored across "
                              "(expected that plane, or none)");
  Manifest manifest = bundle.manifest;
  manifest.symmetry = plane;
  place_muscles(bundle.densities, spec, plane, spec_file, manifest, options);
  return finish(bundle_dir, manifest, bundle.densities, {}, spec.previews, options, t0, /*keep_previews=*/true);
}

BuildReport bundle_info(const std::string& bundle_dir) {
  const auto t0 = Clock::now();
  Bundle bundle = read_bundle(bundle_dir);
  BuildReport report;
  report.bundle = bundle_dir;
  report.symmetry = bundle.manifest.symmetry;
  report.mirrored_mesh = bundle.manifest.mirrored_mesh;
  for (const Density& d : bundle.densities) report.densities.push_back(describe(d));
  report.muscles = static_cast<int>(bundle.densities.front().muscles.size());
  report.calibration = bundle.manifest.calibration;
  report.repair = bundle.manifest.repair;
  report.seconds = since(t0);
  return report;
}

std::string format_report(const BuildReport& r) {
  std::string out = r.bundle + ": " + std::to_string(r.densities.size()) + " densities, " +
                    std::to_string(r.muscles) + " muscles, symmetry plane normal (" + format_double(r.symmetry.normal.x) +
                    ", " + format_double(r.symmetry.normal.y) + ", " + format_double(r.symmetry.normal.z) +
                    ") offset " + format_double(r.symmetry.offset) + (r.symmetry_found ? " (found from the model)" : "") +
                    "\n";
  out += std::string("mesh: ") +
         (r.mirrored_mesh ? "a half of the model and its mirror image, at every density"
                          : "the whole model, not mirrored");
  if (r.model_asymmetry >= 0) {
    char text[160];
    std::snprintf(text, sizeof text, " (the model is %.4f%% of its bounding-box diagonal from its mirror image)",
                  100 * r.model_asymmetry);
    out += text;
  }
  out += "\n";
  if (r.repair) {
    char measures[200];
    const double v = r.repair->volume_change;
    char volume[80] = "not comparable (the model as read encloses none)";
    if (!std::isnan(v)) std::snprintf(volume, sizeof volume, "%+.2f%%", 100 * v);
    std::snprintf(measures, sizeof measures, "moved by %.2f%% of the diagonal (Hausdorff), volume %s",
                  100 * r.repair->hausdorff_ratio, volume);
    out += "model repair: " + r.repair->mode + ", " + measures + "\n";
    for (const std::string& a : r.repair->actions) out += "  " + a + "\n";
  }
  if (r.calibration) {
    const MuscleCalibration& c = *r.calibration;
    out += "muscle calibration: " + c.method + " for elasticity " + to_string(c.elasticity) + ", scales relative to " + c.reference;
    if (!c.match.empty())
      out += ", coarser densities matched to " + c.match + " at strength " + format_double(c.matched_strength);
    out += "\n";
  } else if (r.muscles > 0) {
    out += "muscle calibration: not recorded (a bundle written before commit 4873d2b)\n";
  }
  char line[320];
  std::snprintf(line, sizeof line, "%-10s %8s %8s %8s %8s %10s %10s %9s %12s %12s %9s\n", "density", "target",
                "vertices", "tets", "muscles", "min-dihed", "volume-m3", "vol/model", "hausdorff-%", "max-snap-mm",
                "mesh-s");
  out += line;
  for (const DensityReport& d : r.densities) {
    char ratio[32] = "-", hausdorff[32] = "-";  // unknown in bundles written before commit 611a44c
    if (d.hausdorff_ratio >= 0) {
      std::snprintf(ratio, sizeof ratio, "%.4f", d.volume_ratio);
      std::snprintf(hausdorff, sizeof hausdorff, "%.2f", 100 * d.hausdorff_ratio);
    }
    std::snprintf(line, sizeof line, "%-10s %8s %8lld %8lld %8lld %10.2f %10.5f %9s %12s %12.2f %9.2f\n",
                  d.name.c_str(), d.target_vertices ? std::to_string(d.target_vertices).c_str() : "-", d.vertices,
                  d.tets, d.muscles, d.min_dihedral_deg, d.volume, ratio, hausdorff, d.max_snap_error * 1000.0,
                  d.seconds);
    out += line;
  }
  for (const std::string& p : r.previews) out += "wrote " + r.bundle + "/" + p + "\n";
  if (r.kept_previews > 0)
    out += "kept " + r.bundle + "/previews/ (" + std::to_string(r.kept_previews) +
           " files) from before: they show the bundle as it was; run without --no-previews to render them anew\n";
  std::snprintf(line, sizeof line, "total %.2f s\n", r.seconds);
  out += line;
  return out;
}

std::string format_report_json(const BuildReport& r) {
  json::Json root;
  root["bundle"] = r.bundle;
  root["muscles"] = r.muscles;
  root["symmetry_plane"] = {{"normal", {r.symmetry.normal.x, r.symmetry.normal.y, r.symmetry.normal.z}},
                            {"offset", r.symmetry.offset}};
  root["mesh_symmetry"] = mesh_symmetry_name(r.mirrored_mesh);
  root["model_asymmetry"] = r.model_asymmetry >= 0 ? json::Json(r.model_asymmetry) : json::Json();
  json::Json list = json::Json::array();
  for (const DensityReport& d : r.densities) {
    list.push_back({{"name", d.name},
                    {"target_vertices", d.target_vertices},
                    {"vertices", d.vertices},
                    {"tets", d.tets},
                    {"surface_faces", d.surface_faces},
                    {"muscles", d.muscles},
                    {"min_dihedral_deg", d.min_dihedral_deg},
                    {"volume_m3", d.volume},
                    {"volume_ratio", d.hausdorff_ratio >= 0 ? json::Json(d.volume_ratio) : json::Json()},
                    {"hausdorff_ratio", d.hausdorff_ratio >= 0 ? json::Json(d.hausdorff_ratio) : json::Json()},
                    {"max_snap_error_m", d.max_snap_error},
                    {"mean_snap_error_m", d.mean_snap_error},
                    {"mesh_seconds", d.seconds}});
  }
  root["densities"] = list;
  if (r.calibration) root["muscle_calibration"] = json::calibration_json(*r.calibration);
  root["previews"] = r.previews;
  if (r.repair) root["model_repair"] = json::repair_json(*r.repair);
  root["kept_previews"] = r.kept_previews;
  root["seconds"] = r.seconds;
  return json::dump(root);
}

std::vector<std::string> export_density(const std::string& bundle_dir, const std::string& density,
                                        const std::string& format, const std::string& out_base) {
  Bundle bundle = read_bundle(bundle_dir);
  const Density& d = bundle.density(density);
  if (format == "vtk") {
    write_file_atomic(out_base, format_vtk(d.tet, d.muscles));
    if (d.muscles.empty()) return {out_base};
    // The names of its muscle_index values, beside it: robot.vtk -> robot.muscles.csv.
    const std::string names = (std::filesystem::path(out_base).replace_extension("").string()) + ".muscles.csv";
    write_file_atomic(names, format_vtk_muscle_names(d.muscles));
    return {out_base, names};
  }
  if (format == "tetgen") {
    write_file_atomic(out_base + ".node", format_tetgen_node(d.tet));
    write_file_atomic(out_base + ".ele", format_tetgen_ele(d.tet));
    return {out_base + ".node", out_base + ".ele"};
  }
  throw Error("unknown export format \"" + format + "\", expected vtk or tetgen");
}

}  // namespace softgait::author
