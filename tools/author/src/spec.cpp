#include "softgait/author/spec.h"

#include <cmath>
#include <filesystem>
#include <set>

#include "softgait/author/calibration.h"
#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/muscle.h"

namespace softgait::author {

namespace fs = std::filesystem;

bool is_preview_view(const std::string& view) {
  return view == "side" || view == "top" || view == "front" || view == "iso";
}

namespace {

EndpointSpec parse_endpoint(const json::Json& v, const std::string& file, const std::string& where) {
  EndpointSpec e;
  if (v.is_array()) {
    e.position = json::to_vec3(v, file, where);
    return e;
  }
  if (!v.is_object())
    throw Error(file, 0, where + ": expected [x, y, z] or {\"density\": NAME, \"vertex\": INDEX}");
  json::Object o(v, file, where);
  e.density = o.string("density");
  e.vertex = static_cast<int>(o.integer("vertex", 0, 100'000'000));
  o.finish();
  return e;
}

}  // namespace

AuthorSpec parse_author_spec(const std::string& text, const std::string& file) {
  json::Json root = json::parse(text, file);
  json::Object top(root, file, "");
  AuthorSpec spec;
  if (top.has("model")) {
    std::string model = top.string("model");
    if (model.empty()) top.fail("model", "expected a file name");
    fs::path p(model);
    spec.model = p.is_absolute() ? p.string() : (fs::path(file).parent_path() / p).lexically_normal().string();
  }
  if (top.has("symmetry_plane")) {
    json::Object s = top.object("symmetry_plane");
    Vec3 n = s.vec3("normal");
    double len = norm(n);
    if (!(len > 1e-12) || !std::isfinite(len)) s.fail("normal", "expected a non-zero vector of finite length");
    spec.symmetry = Plane{n / len, s.number("offset", 0.0) / len};
    if (!std::isfinite(spec.symmetry->offset)) s.fail("offset", "expected a finite offset");
    s.finish();
  }
  if (top.has("densities")) {
    const json::Json& list = top.at("densities");
    if (!list.is_array() || list.empty()) top.fail("densities", "expected a non-empty array");
    spec.densities.clear();
    std::set<std::string> names;
    int previous = 0;
    for (size_t i = 0; i < list.size(); ++i) {
      json::Object d(list[i], file, json::item("densities", i));
      DensitySpec ds;
      ds.name = d.string("name");
      if (!is_valid_density_name(ds.name)) d.fail("name", "invalid name \"" + ds.name + "\", expected [a-z0-9_-]+");
      if (!names.insert(ds.name).second) d.fail("name", "duplicate density \"" + ds.name + "\"");
      ds.target_vertices = static_cast<int>(d.integer("vertices", 8, 200'000));
      if (ds.target_vertices <= previous)
        d.fail("vertices", "expected more vertices than the previous density (densities go coarse to fine)");
      previous = ds.target_vertices;
      d.finish();
      spec.densities.push_back(ds);
    }
  }
  if (top.has("muscles")) {
    json::Object m = top.object("muscles");
    spec.muscles.surface_only = m.boolean("surface_only", true);
    if (m.has("calibration")) {
      const std::string c = m.string("calibration");
      const std::optional<CalibrationMethod> method = calibration_method(c);
      if (!method) m.fail("calibration", "is \"" + c + "\", expected \"nonlinear\" or \"linear\"");
      spec.muscles.calibration = *method;
    }
    if (m.has("elasticity")) {
      const std::string e = m.string("elasticity");
      const std::optional<Elasticity> named = elasticity_named(e);
      if (!named) m.fail("elasticity", "is \"" + e + "\", expected \"tet\" or \"nodal\"");
      spec.muscles.elasticity = *named;
    }
    if (m.has("match_strength")) spec.muscles.match_strength = m.number_in("match_strength", 1e-6, 10.0);
    if (m.has("mirror_suffix")) {
      json::Object s = m.object("mirror_suffix");
      spec.muscles.mirror_from = s.string("from");
      spec.muscles.mirror_to = s.string("to");
      s.finish();
      if (spec.muscles.mirror_from.empty() || spec.muscles.mirror_from == spec.muscles.mirror_to)
        m.fail("mirror_suffix", "expected two different, non-empty suffixes");
    }
    const json::Json& list = m.at("list");
    if (!list.is_array()) m.fail("list", "expected an array of muscles");
    std::set<std::string> names;
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string where = json::item("muscles.list", i);
      json::Object e(list[i], file, where);
      MuscleSpecEntry entry;
      entry.name = e.string("name");
      if (!is_valid_muscle_name(entry.name))
        e.fail("name", "invalid muscle name \"" + entry.name + "\", expected 1-64 characters of A-Z a-z 0-9 _ . -");
      entry.a = parse_endpoint(e.at("a"), file, e.where("a"));
      entry.b = parse_endpoint(e.at("b"), file, e.where("b"));
      entry.mirror = e.boolean("mirror", false);
      e.finish();
      if (entry.a.position && entry.b.position && *entry.a.position == *entry.b.position)
        e.fail("b", "the same position as a: a muscle needs two distinct ends");
      std::string mirrored;
      if (entry.mirror) {
        const std::string& from = spec.muscles.mirror_from;
        if (entry.name.size() <= from.size() || entry.name.compare(entry.name.size() - from.size(), from.size(), from) != 0)
          e.fail("name", "a mirrored muscle's name must end in \"" + from + "\" (mirror_suffix.from)");
        mirrored = entry.name.substr(0, entry.name.size() - from.size()) + spec.muscles.mirror_to;
        if (!is_valid_muscle_name(mirrored)) e.fail("name", "mirrored name \"" + mirrored + "\" is not a valid name");
      }
      if (!names.insert(entry.name).second) e.fail("name", "duplicate muscle \"" + entry.name + "\"");
      if (entry.mirror && !names.insert(mirrored).second)
        e.fail("name", "mirrored name \"" + mirrored + "\" is already taken");
      spec.muscles.list.push_back(entry);
    }
    m.finish();
  }
  if (top.has("previews")) {
    json::Object p = top.object("previews");
    spec.previews.width = static_cast<int>(p.integer("width", 16, 4096, 800));
    spec.previews.height = static_cast<int>(p.integer("height", 16, 4096, 600));
    if (p.has("views")) {
      const json::Json& views = p.at("views");
      if (!views.is_array()) p.fail("views", "expected an array of view names");
      spec.previews.views.clear();
      for (size_t i = 0; i < views.size(); ++i) {
        if (!views[i].is_string() || !is_preview_view(views[i].get<std::string>()))
          throw Error(file, 0, json::item("previews.views", i) + ": expected one of side, top, front, iso");
        spec.previews.views.push_back(views[i].get<std::string>());
      }
    }
    p.finish();
  }
  if (top.has("shape_tolerance")) {
    json::Object t = top.object("shape_tolerance");
    spec.shape_tolerance.volume = t.number_in("volume", 0, 1, spec.shape_tolerance.volume);
    spec.shape_tolerance.hausdorff = t.number_in("hausdorff", 0, 1, spec.shape_tolerance.hausdorff);
    t.finish();
  }
  top.finish();
  // The strength calibration solves every density with muscles statically; the vertex target is
  // met within 20%, so refuse targets that could exceed its limit before any meshing.
  if (!spec.muscles.list.empty())
    for (size_t i = 0; i < spec.densities.size(); ++i)
      if (spec.densities[i].target_vertices * 1.2 > kMaxCalibrationVertices)
        throw Error(file, 0, json::item("densities", i) + ".vertices: " + std::to_string(spec.densities[i].target_vertices) +
                                 " with muscles (expected at most " + std::to_string(kMaxCalibrationVertices * 5 / 6) +
                                 ": the muscle strength calibration solves each density statically, limit " +
                                 std::to_string(kMaxCalibrationVertices) + " vertices)");
  return spec;
}

AuthorSpec read_author_spec(const std::string& path) { return parse_author_spec(read_file(path, 16 << 20), path); }

}  // namespace softgait::author
