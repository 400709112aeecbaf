#include "softgait/bundle.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <set>

#include "softgait/bundle_json.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/formats.h"
#include "softgait/json_reader.h"

namespace softgait {

namespace fs = std::filesystem;

bool is_valid_density_name(const std::string& name) {
  if (name.empty() || name.size() > 32) return false;
  for (char c : name)
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-')) return false;
  return true;
}

namespace {

// A file name inside the bundle: no directories, nothing hidden.
bool is_plain_file_name(const std::string& name) {
  return !name.empty() && name.size() < 128 && name.find('/') == std::string::npos &&
         name.find('\\') == std::string::npos && name.front() != '.';
}

std::string hash_files(const std::string& obj, const std::string& tet, const std::string& muscles) {
  return content_hash(obj + tet + muscles);
}

}  // namespace

const Density& Bundle::density(const std::string& name) const {
  std::string names;
  for (const Density& d : densities) {
    if (d.name == name) return d;
    names += (names.empty() ? "" : ", ") + d.name;
  }
  const std::string where = manifest_path.empty() ? std::string("bundle")
                                                  : "bundle " + fs::path(manifest_path).parent_path().string();
  throw Error(where + " has no density \"" + name + "\", expected one of: " + names);
}

Manifest parse_manifest(const std::string& text, const std::string& file) {
  json::Json root = json::parse(text, file);
  json::Object top(root, file, "");
  Manifest m;
  m.format_version = static_cast<int>(top.integer("format_version", 0, 1000000));
  if (m.format_version != kBundleFormatVersion)
    top.fail("format_version", "unsupported version " + std::to_string(m.format_version) + ", expected " +
                                   std::to_string(kBundleFormatVersion));
  m.units = top.string("units");
  if (m.units != "m") top.fail("units", "expected \"m\"");
  json::Object model = top.object("model");
  m.model_name = model.string("name");
  m.source_hash = model.string("source_hash");
  model.finish();
  json::Object sym = top.object("symmetry_plane");
  Vec3 n = sym.vec3("normal");
  double len = norm(n);
  if (!(len > 1e-12) || !std::isfinite(len)) sym.fail("normal", "expected a non-zero vector of finite length");
  // A unit normal (what the author writes) is kept bit for bit: normalising it again can change the
  // last digit, and a bundle read and rewritten would drift.
  if (std::abs(len - 1) < 1e-12) len = 1;
  m.symmetry.normal = n / len;
  m.symmetry.offset = sym.number("offset") / len;
  if (!std::isfinite(m.symmetry.offset)) sym.fail("offset", "expected a finite offset");
  sym.finish();
  if (top.has("mesh_symmetry")) {
    const std::string s = top.string("mesh_symmetry");
    if (s != mesh_symmetry_name(true) && s != mesh_symmetry_name(false))
      top.fail("mesh_symmetry", "\"" + s + "\", expected \"mirrored\" or \"whole\"");
    m.mirrored_mesh = s == mesh_symmetry_name(true);
  }
  const json::Json& list = top.at("densities");
  if (!list.is_array() || list.empty()) top.fail("densities", "expected a non-empty array");
  std::set<std::string> names, files;
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string where = json::item("densities", i);
    json::Object d(list[i], file, where);
    DensityInfo info;
    info.name = d.string("name");
    if (!is_valid_density_name(info.name)) d.fail("name", "invalid name \"" + info.name + "\", expected [a-z0-9_-]+");
    if (!names.insert(info.name).second) d.fail("name", "duplicate density \"" + info.name + "\"");
    json::Object f = d.object("files");
    info.obj_file = f.string("obj");
    info.tet_file = f.string("tet");
    info.muscles_file = f.string("muscles");
    f.finish();
    for (const std::string* name : {&info.obj_file, &info.tet_file, &info.muscles_file}) {
      if (!is_plain_file_name(*name)) d.fail("files", "\"" + *name + "\" is not a plain file name inside the bundle");
      if (!files.insert(*name).second) d.fail("files", "\"" + *name + "\" is named twice");
    }
    json::Object c = d.object("counts");
    info.vertex_count = c.integer("vertices", 4, 5'000'000);
    info.tet_count = c.integer("tets", 1, 30'000'000);
    info.muscle_count = c.integer("muscles", 0, 100'000);
    c.finish();
    info.hash = d.string("hash");
    if (d.has("shape")) {
      json::Object sh = d.object("shape");
      DensityShape shape;
      shape.volume_ratio = sh.number_in("volume_ratio", 0, 1e6);
      shape.hausdorff_ratio = sh.number_in("hausdorff_ratio", 0, 1e6);
      sh.finish();
      info.shape = shape;
    }
    d.finish();
    m.densities.push_back(info);
  }
  if (top.has("muscle_calibration")) {
    json::Object c = top.object("muscle_calibration");
    MuscleCalibration cal;
    cal.method = c.string("method");
    if (cal.method != "linear" && cal.method != "nonlinear")
      c.fail("method", "\"" + cal.method + "\" is not a calibration, expected \"linear\" or \"nonlinear\"");
    auto density = [&](const std::string& key) {
      const std::string name = c.string(key);
      if (!names.count(name)) c.fail(key, "\"" + name + "\" is not one of the bundle's densities");
      return name;
    };
    cal.reference = density("reference_density");
    if (c.has("match_density")) {
      if (cal.method != "nonlinear") c.fail("match_density", "only a nonlinear calibration matches densities");
      cal.match = density("match_density");
      cal.matched_strength = c.number_in("matched_strength", 1e-12, 1e6);
    }
    if (c.has("elasticity")) {
      const std::string e = c.string("elasticity");
      const std::optional<Elasticity> named = elasticity_named(e);
      if (!named) c.fail("elasticity", "\"" + e + "\" is not an elastic formulation, expected \"tet\" or \"nodal\"");
      cal.elasticity = *named;
    }
    c.finish();
    m.calibration = cal;
  }
  if (top.has("model_repair")) {
    json::Object r = top.object("model_repair");
    ModelRepair repair;
    repair.mode = r.string("mode");
    if (repair.mode != "fix" && repair.mode != "wrap")
      r.fail("mode", "\"" + repair.mode + "\" is not a repair, expected \"fix\" or \"wrap\"");
    const json::Json& actions = r.at("actions");
    if (!actions.is_array()) r.fail("actions", "expected an array of strings");
    for (size_t i = 0; i < actions.size(); ++i) {
      if (!actions[i].is_string()) r.fail(json::item("actions", i), "expected a string");
      repair.actions.push_back(actions[i].get<std::string>());
    }
    repair.hausdorff_ratio = r.number_in("hausdorff_ratio", 0, 1e6);
    if (r.at("volume_change").is_null())
      repair.volume_change = std::nan("");
    else
      repair.volume_change = r.number_in("volume_change", -1, 1e6);
    r.finish();
    m.repair = repair;
  }
  top.finish();
  return m;
}

std::string format_manifest(const Manifest& m) {
  json::Json root;
  root["format_version"] = m.format_version;
  root["units"] = m.units;
  root["model"] = {{"name", m.model_name}, {"source_hash", m.source_hash}};
  root["symmetry_plane"] = {{"normal", {m.symmetry.normal.x, m.symmetry.normal.y, m.symmetry.normal.z}},
                            {"offset", m.symmetry.offset}};
  root["mesh_symmetry"] = mesh_symmetry_name(m.mirrored_mesh);
  json::Json list = json::Json::array();
  for (const DensityInfo& d : m.densities) {
    json::Json e;
    e["name"] = d.name;
    e["files"] = {{"obj", d.obj_file}, {"tet", d.tet_file}, {"muscles", d.muscles_file}};
    e["counts"] = {{"vertices", d.vertex_count}, {"tets", d.tet_count}, {"muscles", d.muscle_count}};
    e["hash"] = d.hash;
    if (d.shape) e["shape"] = {{"volume_ratio", d.shape->volume_ratio}, {"hausdorff_ratio", d.shape->hausdorff_ratio}};
    list.push_back(e);
  }
  root["densities"] = list;
  if (m.calibration) root["muscle_calibration"] = json::calibration_json(*m.calibration);
  if (m.repair) root["model_repair"] = json::repair_json(*m.repair);
  return json::dump(root);
}

json::Json json::repair_json(const ModelRepair& repair) {
  json::Json r;
  r["mode"] = repair.mode;
  r["actions"] = repair.actions;
  r["hausdorff_ratio"] = repair.hausdorff_ratio;
  r["volume_change"] = std::isnan(repair.volume_change) ? json::Json() : json::Json(repair.volume_change);
  return r;
}

json::Json json::calibration_json(const MuscleCalibration& calibration) {
  Json c;
  c["method"] = calibration.method;
  c["reference_density"] = calibration.reference;
  c["elasticity"] = to_string(calibration.elasticity);
  if (!calibration.match.empty()) {
    c["match_density"] = calibration.match;
    c["matched_strength"] = calibration.matched_strength;
  }
  return c;
}

std::string bundle_hash(const Manifest& m) {
  std::string all = m.source_hash;
  for (const DensityInfo& d : m.densities) all += d.name + ":" + d.hash + ";";
  return content_hash(all);
}

Bundle read_bundle(const std::string& dir) {
  const std::string manifest_path = (fs::path(dir) / "bundle.json").string();
  if (!fs::is_directory(dir)) throw Error(dir, 0, "is not a bundle folder (expected a folder with bundle.json)");
  Bundle b;
  b.manifest = parse_manifest(read_file(manifest_path, 1 << 20), manifest_path);
  b.manifest_path = manifest_path;
  for (const DensityInfo& info : b.manifest.densities) {
    const std::string obj_path = (fs::path(dir) / info.obj_file).string();
    const std::string tet_path = (fs::path(dir) / info.tet_file).string();
    const std::string mus_path = (fs::path(dir) / info.muscles_file).string();
    ReadLimits limits;
    const std::string obj_text = read_file(obj_path, limits.max_file_bytes);
    const std::string tet_text = read_file(tet_path, limits.max_file_bytes);
    const std::string mus_text = read_file(mus_path, 64LL << 20);
    const std::string hash = hash_files(obj_text, tet_text, mus_text);
    if (hash != info.hash)
      throw Error(manifest_path, 0, "density \"" + info.name + "\": content hash " + hash +
                                        " does not match the manifest's " + info.hash +
                                        " (files changed after export?)");
    Density d;
    d.name = info.name;
    d.shape = info.shape;
    d.tet = parse_tet(tet_text, tet_path, limits);
    d.surface = parse_obj(obj_text, obj_path, limits);
    d.muscles = parse_muscles(mus_text, mus_path, static_cast<long long>(d.tet.vertices.size()));
    auto check = [&](const std::string& what, long long found, long long expected) {
      if (found != expected)
        throw Error(manifest_path, 0, "density \"" + info.name + "\": " + what + " count is " +
                                          std::to_string(expected) + " in the manifest but " + std::to_string(found) +
                                          " in the files");
    };
    check("vertex", static_cast<long long>(d.tet.vertices.size()), info.vertex_count);
    check("tet", static_cast<long long>(d.tet.tets.size()), info.tet_count);
    check("muscle", static_cast<long long>(d.muscles.size()), info.muscle_count);
    const size_t boundary_faces = boundary_surface(d.tet).faces.size();
    if (d.surface.faces.size() != boundary_faces)
      throw Error(obj_path, 0, std::to_string(d.surface.faces.size()) + " faces, but the boundary of " +
                                   info.tet_file + " has " + std::to_string(boundary_faces));
    b.densities.push_back(std::move(d));
  }
  return b;
}

void write_bundle(const std::string& dir, const Manifest& manifest_in, const std::vector<Density>& densities,
                  const std::function<void(const std::string& tmp_dir)>& extra) {
  if (densities.empty()) throw Error(dir, 0, "a bundle needs at least one density");
  Manifest manifest = manifest_in;
  manifest.densities.clear();
  struct Files { std::string obj, tet, muscles; };
  std::vector<Files> texts;
  std::set<std::string> names;
  for (const Density& d : densities) {
    if (!is_valid_density_name(d.name)) throw Error(dir, 0, "invalid density name \"" + d.name + "\"");
    if (!names.insert(d.name).second) throw Error(dir, 0, "duplicate density name \"" + d.name + "\"");
    Files f{format_obj(d.surface), format_tet(d.tet), format_muscles(d.muscles)};
    // Never write what the reader would refuse: parse every file back first.
    parse_tet(f.tet, d.name + ".tet");
    parse_obj(f.obj, d.name + ".obj");
    parse_muscles(f.muscles, d.name + ".muscles.txt", static_cast<long long>(d.tet.vertices.size()));
    DensityInfo info;
    info.name = d.name;
    info.obj_file = d.name + ".obj";
    info.tet_file = d.name + ".tet";
    info.muscles_file = d.name + ".muscles.txt";
    info.vertex_count = static_cast<long long>(d.tet.vertices.size());
    info.tet_count = static_cast<long long>(d.tet.tets.size());
    info.muscle_count = static_cast<long long>(d.muscles.size());
    info.hash = hash_files(f.obj, f.tet, f.muscles);
    info.shape = d.shape;
    manifest.densities.push_back(info);
    texts.push_back(std::move(f));
  }
  const std::string manifest_text = format_manifest(manifest);
  parse_manifest(manifest_text, "bundle.json");

  const fs::path target(dir);
  const fs::path tmp = target.string() + ".tmp-" + std::to_string(::getpid());
  const fs::path old = target.string() + ".old-" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(tmp, ec);
  if (!fs::create_directories(tmp, ec) || ec)
    throw Error(dir, 0, "cannot create the bundle folder: " + ec.message());
  try {
    for (size_t i = 0; i < texts.size(); ++i) {
      const DensityInfo& info = manifest.densities[i];
      write_file_atomic((tmp / info.obj_file).string(), texts[i].obj);
      write_file_atomic((tmp / info.tet_file).string(), texts[i].tet);
      write_file_atomic((tmp / info.muscles_file).string(), texts[i].muscles);
    }
    if (extra) extra(tmp.string());
    write_file_atomic((tmp / "bundle.json").string(), manifest_text);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  if (fs::exists(target)) {
    if (!fs::is_directory(target) || !fs::exists(target / "bundle.json")) {
      fs::remove_all(tmp, ec);
      throw Error(dir, 0, "exists and is not a bundle: refusing to replace it");
    }
    fs::rename(target, old, ec);
    if (ec) {
      fs::remove_all(tmp, ec);
      throw Error(dir, 0, "cannot replace the existing bundle: " + ec.message());
    }
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    std::error_code ignore;
    if (fs::exists(old)) fs::rename(old, target, ignore);
    fs::remove_all(tmp, ignore);
    throw Error(dir, 0, "cannot move the bundle into place: " + ec.message());
  }
  fs::remove_all(old, ec);
}

}  // namespace softgait
