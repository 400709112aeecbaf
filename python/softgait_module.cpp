// The Python module softgait._softgait (docs/python.md): thin bindings of the bundle reader, the
// genome, simulate() and the thread pool. Every check and every number comes from the C++ libraries;
// the Python package softgait (softgait/__init__.py) adds the pandas readers of run folders.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/parallel.h"
#include "softgait/version.h"
#include "softgait/evolve/experiment.h"
#include "softgait/evolve/fidelity.h"
#include "softgait/evolve/genome.h"
#include "softgait/evolve/problem.h"
#include "softgait/evolve/run.h"
#include "softgait/evolve/run_folder.h"
#include "softgait/evolve/trajectory.h"

namespace py = pybind11;
using namespace softgait;
using namespace softgait::evolve;

namespace {

std::string path_of(const py::object& path, const std::string& what);

/// A bundle read once, with its densities compiled on first use and shared by every simulation.
class PyBundle {
 public:
  explicit PyBundle(const std::string& path)
      : m_path(path), m_absolute(std::filesystem::absolute(path).string()), m_bundle(read_bundle(path)) {}
  explicit PyBundle(const py::object& path) : PyBundle(path_of(path, "bundle")) {}
  const std::string& path() const { return m_path; }
  /// The folder as an absolute path when read, for what reads it again (fidelity) after a chdir.
  const std::string& absolute_path() const { return m_absolute; }
  const Bundle& bundle() const { return m_bundle; }
  /// `density`, or the first density when empty (as `softgait-evolve eval`).
  std::string resolve(const std::optional<std::string>& density) const {
    if (!density || density->empty()) return m_bundle.manifest.densities.front().name;
    m_bundle.density(*density);  // throws naming the available ones
    return *density;
  }
  std::shared_ptr<const SoftBodyModel> model(const std::string& density) const {
    std::lock_guard<std::mutex> lock(m_mutex);
    auto& slot = m_models[density];
    if (!slot) slot = compile_density(m_bundle, density);
    return slot;
  }
  std::vector<std::string> muscle_names(const std::string& density) const {
    std::vector<std::string> names;
    for (const Muscle& m : m_bundle.density(density).muscles) names.push_back(m.name);
    return names;
  }

 private:
  std::string m_path, m_absolute;
  Bundle m_bundle;
  mutable std::mutex m_mutex;
  mutable std::map<std::string, std::shared_ptr<const SoftBodyModel>> m_models;
};

/// #P points as a (P, 3) array.
py::array_t<double> vec3_array(const std::vector<Vec3>& v) {
  py::array_t<double> out({py::ssize_t(v.size()), py::ssize_t(3)});
  if (!v.empty()) std::memcpy(out.mutable_data(), v.data(), v.size() * sizeof(Vec3));
  return out;
}
/// frames x vertices points as a (frames, vertices, 3) array.
py::array_t<double> frames_array(const std::vector<Vec3>& v, py::ssize_t frames, py::ssize_t vertices) {
  py::array_t<double> out({frames, vertices, py::ssize_t(3)});
  if (!v.empty()) std::memcpy(out.mutable_data(), v.data(), v.size() * sizeof(Vec3));
  return out;
}
static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 is three packed doubles");
py::array_t<double> point(Vec3 p) {
  const double xyz[3] = {p.x, p.y, p.z};
  return py::array_t<double>(py::ssize_t(3), xyz);
}

template <size_t N>
py::array_t<std::int64_t> index_array(const std::vector<std::array<int, N>>& v) {
  py::array_t<std::int64_t> out({py::ssize_t(v.size()), py::ssize_t(N)});
  std::int64_t* d = out.mutable_data();
  for (size_t i = 0; i < v.size(); ++i)
    for (size_t k = 0; k < N; ++k) d[N * i + k] = v[i][k];
  return out;
}

GeneScale gene_scale(const std::string& name) {
  if (name == "unit") return GeneScale::Unit;
  if (name == "physical") return GeneScale::Physical;
  throw Error("scale: \"" + name + "\", expected \"unit\" or \"physical\"");
}

/// A str or os.PathLike argument as a path; Error naming `what` otherwise.
std::string path_of(const py::object& path, const std::string& what) {
  if (!py::isinstance<py::str>(path) && !py::hasattr(path, "__fspath__"))
    throw Error(what + ": expected a path (str or os.PathLike), found " + py::str(py::type::of(path).attr("__name__")).cast<std::string>());
  return py::module_::import("os").attr("fspath")(path).cast<std::string>();
}

/// A dict as JSON text; Error naming `what` when it holds NaN, an infinity or something JSON has not.
std::string json_text(const py::dict& d, const std::string& what) {
  try {
    return py::module_::import("json").attr("dumps")(d, py::arg("allow_nan") = false).cast<std::string>();
  } catch (const py::error_already_set& e) {
    throw Error(what + ": " + py::str(e.value()).cast<std::string>() + " (expected finite numbers, strings, lists and dicts)");
  }
}

constexpr const char* kCaller = "simulate()";

/// The settings `softgait-evolve eval --config CONFIG --steps STEPS` simulates with; CONFIG is a
/// path (an experiment JSON or a run's config.json; "" for the defaults), a dict of experiment keys,
/// or None (the defaults).
SimSettings resolve_settings(const py::object& config, std::optional<long long> steps) {
  if (py::isinstance<py::dict>(config)) {
    Overrides o;
    o.steps = steps;
    o.source = kCaller;
    return apply_overrides(parse_experiment(json_text(config, "config dict"), "config dict"), o).sim;
  }
  if (!config.is_none() && !py::isinstance<py::str>(config) && !py::hasattr(config, "__fspath__"))
    throw Error(std::string("config: expected a path, a dict of experiment keys or None, found ") +
                py::str(py::type::of(config).attr("__name__")).cast<std::string>());
  return settings_with_steps(config.is_none() ? std::string() : path_of(config, "config"), steps, kCaller).sim;
}

/// `genome` checked as a genome file for `muscles` is (bounds, muscle count and names).
Genome checked(const Genome& genome, const std::vector<std::string>& muscles) {
  check_genome(genome, muscles, "genome");
  return genome;
}

/// One simulation as Python sees it.
struct PyResult {
  std::string density;
  long steps = 0;       ///< asked for
  int configured_substeps = 0;
  SimResult sim;
  double seconds = 0;
  std::optional<Trajectory> trajectory;
};

PyResult run_one(const PyBundle& b, const std::string& density, const Genome& genome, const SimSettings& s,
                 std::optional<long> record_every) {
  const std::shared_ptr<const SoftBodyModel> model = b.model(density);
  PyResult r;
  r.density = density;
  r.steps = s.steps;
  r.configured_substeps = s.substeps;
  const auto t0 = std::chrono::steady_clock::now();
  if (record_every) {
    r.trajectory.emplace();
    r.sim = simulate_recorded(*model, genome.properties, genome.gait, s, *record_every, &*r.trajectory);
  } else {
    r.sim = simulate(*model, genome.properties, genome.gait, s);
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

struct Prepared {
  std::string density;
  SimSettings settings;
  std::vector<std::string> muscles;
};
Prepared prepare(const PyBundle& b, const std::optional<std::string>& density, const py::object& config,
                 std::optional<long long> steps, const std::optional<std::array<double, 3>>& start_offset) {
  Prepared p;
  p.density = b.resolve(density);
  p.settings = resolve_settings(config, steps);
  if (start_offset) p.settings.start_offset = {(*start_offset)[0], (*start_offset)[1], (*start_offset)[2]};
  check_calibration(b.bundle(), p.settings);
  p.muscles = b.muscle_names(p.density);
  return p;
}

py::dict property_info(const MaterialProperty& p) {
  py::dict d;
  d["name"] = p.name;
  d["unit"] = p.unit;
  d["lo"] = p.bounds.lo;
  d["hi"] = p.bounds.hi;
  d["default"] = Material{}.*p.member;
  d["description"] = p.description;
  return d;
}

py::dict genome_dict(const Genome& g) {
  return py::module_::import("json").attr("loads")(format_genome(g));
}
Genome genome_from_dict(const py::dict& d, const std::optional<std::vector<std::string>>& muscles) {
  return parse_genome(json_text(d, "genome dict"), "genome dict", muscles.value_or(std::vector<std::string>{}));
}

/// Muscle names from a list of names or a Bundle (its first density's).
std::vector<std::string> muscles_of(const py::object& muscles_or_bundle) {
  if (py::isinstance<PyBundle>(muscles_or_bundle)) {
    const PyBundle& b = muscles_or_bundle.cast<const PyBundle&>();
    return b.muscle_names(b.resolve(std::nullopt));
  }
  try {
    if (!py::isinstance<py::str>(muscles_or_bundle)) return muscles_or_bundle.cast<std::vector<std::string>>();
  } catch (const py::cast_error&) {
  }
  throw Error("muscles: expected a list of muscle names or a Bundle, found " +
              py::str(py::type::of(muscles_or_bundle).attr("__name__")).cast<std::string>());
}

std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

std::string property_names() {
  std::string names;
  for (const MaterialProperty& p : kMaterialProperties) names += (names.empty() ? "" : ", ") + std::string(p.name);
  return names;
}

// The default material with the properties named in `properties` (a dict name -> number) set;
// `where` names the argument in errors.
Material material_from(const py::dict& properties, const std::string& where) {
  Material m;
  for (const auto& [key, value] : properties) {
    const std::string name = py::str(key);
    const MaterialProperty* p = nullptr;
    for (const MaterialProperty& q : kMaterialProperties)
      if (name == q.name) p = &q;
    if (!p) throw Error(where + "." + name + ": unknown property, expected one of " + property_names());
    try {
      if (py::isinstance<py::str>(value)) throw py::cast_error();
      m.*p->member = value.cast<double>();
    } catch (const py::cast_error&) {
      throw Error(where + "." + name + ": expected a number, found " +
                  py::str(py::type::of(value).attr("__name__")).cast<std::string>());
    }
  }
  return m;
}

}  // namespace

// The module's bindings, one declaration per class, function and argument as pybind11 spells
// them (the conversions live in the helpers above): a table more than logic, long by nature.
PYBIND11_MODULE(_softgait, m) {
  m.doc() = "softgait: soft robots whose gait and material co-evolve (docs/python.md)";
  m.attr("__version__") = kVersion;
  m.attr("commit") = build_commit();
  py::register_exception<Error>(m, "Error", PyExc_ValueError);

  // ---- bundles
  py::class_<PyBundle, std::shared_ptr<PyBundle>>(m, "Bundle", "A bundle folder softgait-author wrote, read and checked.")
      .def(py::init<const py::object&>(), py::arg("path"))
      .def_property_readonly("path", &PyBundle::path)
      .def_property_readonly("densities", [](const PyBundle& b) {
        std::vector<std::string> names;
        for (const DensityInfo& d : b.bundle().manifest.densities) names.push_back(d.name);
        return names;
      }, "Density names, coarse to fine.")
      .def_property_readonly("hash", [](const PyBundle& b) { return bundle_hash(b.bundle().manifest); })
      .def_property_readonly("mirrored_mesh", [](const PyBundle& b) { return b.bundle().manifest.mirrored_mesh; })
      .def_property_readonly("manifest", [](const PyBundle& b) {
        return py::module_::import("json").attr("loads")(read_file(b.bundle().manifest_path));
      }, "bundle.json as a dict.")
      .def("muscles", [](const PyBundle& b, const std::optional<std::string>& density) {
        return b.muscle_names(b.resolve(density));
      }, py::arg("density") = py::none(), "Muscle names of a density (default: the first), in gait order.")
      .def("mesh", [](const PyBundle& b, const std::optional<std::string>& density) {
        const Density& d = b.bundle().density(b.resolve(density));
        py::dict out;
        out["name"] = d.name;
        out["vertices"] = vec3_array(d.tet.vertices);
        out["tets"] = index_array(d.tet.tets);
        std::vector<int> surface_to_tet;
        const SurfaceMesh boundary = boundary_surface(d.tet, &surface_to_tet);
        std::vector<std::array<int, 3>> faces = boundary.faces;  // in tet-vertex numbers
        for (auto& f : faces)
          for (int& v : f) v = surface_to_tet[static_cast<size_t>(v)];
        out["boundary_faces"] = index_array(faces);
        py::list muscles;
        for (const Muscle& mu : d.muscles) {
          py::dict md;
          md["name"] = mu.name;
          md["vertices"] = py::make_tuple(mu.vertices[0], mu.vertices[1]);
          md["anchors"] = vec3_array({mu.anchors[0], mu.anchors[1]});
          md["strength_scale"] = py::make_tuple(mu.strength_scale[0], mu.strength_scale[1], mu.strength_scale[2]);
          muscles.append(md);
        }
        out["muscles"] = muscles;
        if (d.shape) {
          out["volume_ratio"] = d.shape->volume_ratio;
          out["hausdorff_ratio"] = d.shape->hausdorff_ratio;
        }
        return out;
      }, py::arg("density") = py::none(),
         "A density's mesh: vertices (V, 3) float64 in m, tets (T, 4) int64, boundary_faces (F, 3) int64 "
         "(outward, tet-vertex numbers), muscles (name, vertices, anchors, strength_scale), shape measures.")
      .def("__repr__", [](const PyBundle& b) { return "softgait.Bundle('" + b.path() + "')"; })
      // Pickled as its path (for multiprocessing): the other process reads and checks it again.
      .def(py::pickle([](const PyBundle& b) { return b.path(); },
                      [](const std::string& path) { return std::make_shared<PyBundle>(path); }));

  // ---- genomes
  py::class_<Genome>(m, "Genome", "A gait (period, duty, phase per muscle) and the four material properties.")
      .def(py::init([](std::vector<std::string> muscles, py::array_t<double, py::array::c_style | py::array::forcecast> gait,
                       const py::dict& properties) {
             if (gait.ndim() != 2 || gait.shape(1) != 3 || size_t(gait.shape(0)) != muscles.size())
               throw Error("gait: an array of shape " + shape_of(gait) + ", expected (" + std::to_string(muscles.size()) +
                           ", 3): period, duty, phase per muscle");
             Genome g;
             g.muscles = std::move(muscles);
             for (py::ssize_t i = 0; i < gait.shape(0); ++i) g.gait.push_back({gait.at(i, 0), gait.at(i, 1), gait.at(i, 2)});
             g.properties = material_from(properties, "properties");
             return checked(g, {});
           }),
           py::arg("muscles"), py::arg("gait"), py::arg("properties") = py::dict(),
           "Muscle names, a (M, 3) array of period (s), duty, phase (s), and properties (missing ones take their defaults).")
      .def_readonly("muscles", &Genome::muscles)
      .def_property_readonly("gait", [](const Genome& g) {
        py::array_t<double> a({py::ssize_t(g.gait.size()), py::ssize_t(3)});
        for (size_t i = 0; i < g.gait.size(); ++i) {
          a.mutable_at(i, 0) = g.gait[i].period;
          a.mutable_at(i, 1) = g.gait[i].duty;
          a.mutable_at(i, 2) = g.gait[i].phase;
        }
        return a;
      }, "(M, 3) float64: period (s), duty, phase (s) per muscle (a copy).")
      .def_property_readonly("properties", [](const Genome& g) {
        py::dict d;
        for (const MaterialProperty& p : kMaterialProperties) d[p.name] = g.properties.*p.member;
        return d;
      })
      .def("to_dict", &genome_dict, "The genome file's JSON object.")
      .def_property_readonly("hash", [](const Genome& g) { return genome_hash(g.gait, g.properties); },
                             "Identity of the genes (32 hex digits): the genome column of individuals.csv.")
      .def_static("from_dict", &genome_from_dict, py::arg("data"), py::arg("muscles") = py::none(),
                  "A genome from a genome file's JSON object (checked as the file is).")
      .def_static("read", [](const py::object& path, const py::object& muscles) {
        return read_genome(path_of(path, "genome"), muscles.is_none() ? std::vector<std::string>{} : muscles_of(muscles));
      }, py::arg("path"), py::arg("muscles") = py::none(), "Read a genome file; muscles (names or a Bundle) checks its muscles.")
      .def("write", [](const Genome& g, const py::object& path) { write_file_atomic(path_of(path, "genome"), format_genome(g)); },
           py::arg("path"), "Write a genome file (to a temporary name, renamed into place).")
      .def("to_vector", [](const Genome& g, const std::string& scale) {
        const std::vector<double> v = to_vector(g, gene_scale(scale));
        return py::array_t<double>(py::ssize_t(v.size()), v.data());
      }, py::arg("scale") = "unit", "The 3 M + 4 genes as a flat array (see gene_layout).")
      .def_static("from_vector", [](py::array_t<double, py::array::c_style | py::array::forcecast> v,
                                    const py::object& muscles, const std::string& scale) {
        if (v.ndim() != 1) throw Error("gene vector: an array of shape " + shape_of(v) + ", expected a 1-D array");
        return from_vector(std::vector<double>(v.data(), v.data() + v.size()), muscles_of(muscles), gene_scale(scale));
      }, py::arg("genes"), py::arg("muscles"), py::arg("scale") = "unit",
         "The genome a flat array encodes; muscles: names or a Bundle (its first density's).")
      .def("__eq__", [](const Genome& a, const Genome& b) { return format_genome(a) == format_genome(b); })
      .def("__repr__", [](const Genome& g) {
        return "softgait.Genome(" + std::to_string(g.gait.size()) + " muscles, key " + genome_key(g.gait, g.properties, "") + ")";
      })
      .def(py::pickle([](const Genome& g) { return format_genome(g); },
                      [](const std::string& text) { return parse_genome(text, "pickled genome"); }));

  m.def("random_genome", [](const PyBundle& b, std::uint64_t seed, const std::optional<std::string>& density) {
    const std::vector<std::string> muscles = b.muscle_names(b.resolve(density));
    const Candidate c = eval_seed_candidate(seed, muscles.size());
    return Genome{muscles, c.gait, c.properties};
  }, py::arg("bundle"), py::arg("seed"), py::arg("density") = py::none(),
     "The random genome `softgait-evolve eval --seed SEED` draws.");

  m.def("gene_layout", [](const py::object& muscles, const std::string& scale) {
    py::list out;
    for (const GeneInfo& g : gene_layout(muscles_of(muscles), gene_scale(scale))) {
      py::dict d;
      d["name"] = g.name;
      d["unit"] = g.unit;
      d["lo"] = g.lo;
      d["hi"] = g.hi;
      out.append(d);
    }
    return out;
  }, py::arg("muscles"), py::arg("scale") = "unit",
     "The flat vector's genes (name, unit, lo, hi): per muscle period, duty, phase, then the properties.");

  m.def("material_properties", [] {
    py::list out;
    for (const MaterialProperty& p : kMaterialProperties) out.append(property_info(p));
    return out;
  }, "The evolved properties: name, unit, bounds, default, description.");
  py::dict gait_bounds;
  gait_bounds["period"] = py::make_tuple(kPeriodRange.lo, kPeriodRange.hi);
  gait_bounds["duty"] = py::make_tuple(kDutyRange.lo, kDutyRange.hi);
  m.attr("GAIT_BOUNDS") = gait_bounds;

  // ---- simulations
  py::class_<Trajectory>(m, "Trajectory", "A simulation step by step (simulate(record_every=...)).")
      .def_property_readonly("time", [](const Trajectory& t) {
        return py::array_t<double>(py::ssize_t(t.time.size()), t.time.data());
      }, "(S + 1,) s, step k at k dt.")
      .def_property_readonly("com", [](const Trajectory& t) { return vec3_array(t.com); },
                             "(S + 1, 3) m, the centre of mass at every step from the start.")
      .def_property_readonly("activations", [](const Trajectory& t) {
        const py::ssize_t steps = py::ssize_t(t.time.size());
        const py::ssize_t muscles = steps ? py::ssize_t(t.active.size()) / steps : 0;
        py::array_t<bool> a({steps, muscles});
        for (size_t i = 0; i < t.active.size(); ++i) a.mutable_data()[i] = t.active[i] != 0;
        return a;
      }, "(S + 1, M) bool: whether each muscle pulls at each step's time.")
      .def_property_readonly("frame_steps", [](const Trajectory& t) {
        return py::array_t<long>(py::ssize_t(t.frame_steps.size()), t.frame_steps.data());
      }, "(F,) the steps whose node positions were kept.")
      .def_property_readonly("positions", [](const Trajectory& t) {
        const py::ssize_t frames = py::ssize_t(t.frame_steps.size());
        const py::ssize_t vertices = frames ? py::ssize_t(t.positions.size()) / frames : 0;
        return frames_array(t.positions, frames, vertices);
      }, "(F, V, 3) m, node positions at frame_steps.");

  py::class_<PyResult>(m, "Result", "One simulation: what `softgait-evolve eval` reports, and more.")
      .def_readonly("density", &PyResult::density)
      .def_readonly("steps", &PyResult::steps)
      .def_property_readonly("steps_done", [](const PyResult& r) { return r.sim.steps_done; })
      .def_property_readonly("fitness", [](const PyResult& r) { return r.sim.fitness; })
      .def_property_readonly("distance", [](const PyResult& r) { return r.sim.distance; })
      .def_property_readonly("status", [](const PyResult& r) { return to_string(r.sim.status); })
      .def_property_readonly("reason", [](const PyResult& r) { return r.sim.diverged_reason; })
      .def_property_readonly("heading", [](const PyResult& r) { return r.sim.heading; })
      .def_property_readonly("path_length", [](const PyResult& r) { return r.sim.path_length; })
      .def_property_readonly("com_start", [](const PyResult& r) { return point(r.sim.com_start); })
      .def_property_readonly("com_end", [](const PyResult& r) { return point(r.sim.com_end); })
      .def_property_readonly("substeps", [](const PyResult& r) { return r.sim.substeps; })
      .def_property_readonly("retried", [](const PyResult& r) { return r.sim.substeps != r.configured_substeps; })
      .def_property_readonly("discarded_steps", [](const PyResult& r) { return r.sim.discarded_steps; })
      .def_property_readonly("solves", [](const PyResult& r) { return r.sim.solves; })
      .def_readonly("seconds", &PyResult::seconds)
      .def_property_readonly("final_positions", [](const PyResult& r) {
        return vec3_array(r.sim.final_positions);
      })
      .def_property_readonly("trajectory", [](const PyResult& r) -> const Trajectory* {
        return r.trajectory ? &*r.trajectory : nullptr;
      }, py::return_value_policy::reference_internal, "The Trajectory when simulate() was given record_every, else None.")
      .def("as_dict", [](const PyResult& r) {
        py::dict d;
        d["density"] = r.density;
        d["steps"] = r.steps;
        d["steps_done"] = r.sim.steps_done;
        d["fitness"] = r.sim.fitness;
        d["distance"] = r.sim.distance;
        d["status"] = to_string(r.sim.status);
        d["reason"] = r.sim.diverged_reason;
        d["heading"] = r.sim.heading;
        d["path_length"] = r.sim.path_length;
        d["substeps"] = r.sim.substeps;
        d["discarded_steps"] = r.sim.discarded_steps;
        d["seconds"] = r.seconds;
        return d;
      }, "The scalar fields, for a pandas row.")
      .def("__repr__", [](const PyResult& r) {
        return "softgait.Result(" + r.density + ", distance " + std::to_string(r.sim.distance) + " m, " +
               (to_string(r.sim.status)) + ")";
      });

  m.def("simulate", [](const PyBundle& b, const Genome& genome, const std::optional<std::string>& density,
                       std::optional<long long> steps, const py::object& config, std::optional<long> record_every,
                       const std::optional<std::array<double, 3>>& start_offset) {
    const Prepared p = prepare(b, density, config, steps, start_offset);
    const Genome g = checked(genome, p.muscles);
    py::gil_scoped_release release;
    return run_one(b, p.density, g, p.settings, record_every);
  }, py::arg("bundle"), py::arg("genome"), py::arg("density") = py::none(), py::arg("steps") = py::none(),
     py::arg("config") = py::none(), py::arg("record_every") = py::none(), py::arg("start_offset") = py::none(),
     "Simulate one genome on a density (default: the bundle's first) with the settings of `config` (an "
     "experiment JSON or run config.json path, a dict of experiment keys, or None for the defaults) and "
     "`steps`. record_every=None keeps no trajectory; 0 keeps the centre of mass and activations of every "
     "step; N > 0 also the node positions of every N-th step and of the last.");

  m.def("evaluate", [](const PyBundle& b, const std::vector<Genome>& genomes, const std::optional<std::string>& density,
                       std::optional<long long> steps, const py::object& config, int threads) {
    if (const std::string e = thread_request_error(threads); !e.empty()) throw Error("threads: " + e);
    const Prepared p = prepare(b, density, config, steps, std::nullopt);
    std::vector<Genome> checked_genomes;
    for (size_t i = 0; i < genomes.size(); ++i) {
      try {
        checked_genomes.push_back(checked(genomes[i], p.muscles));
      } catch (const Error& e) {
        throw Error("genomes[" + std::to_string(i) + "]: " + e.what());
      }
    }
    std::vector<PyResult> out(genomes.size());
    py::gil_scoped_release release;
    b.model(p.density);  // compiled once, before the threads share it
    parallel_for(out.size(), threads, [&](size_t i) { out[i] = run_one(b, p.density, checked_genomes[i], p.settings, std::nullopt); });
    return out;
  }, py::arg("bundle"), py::arg("genomes"), py::arg("density") = py::none(), py::arg("steps") = py::none(),
     py::arg("config") = py::none(), py::arg("threads") = 0,
     "simulate() for many genomes on `threads` threads (0: one per usable CPU); results in input order, "
     "bitwise the same on any number of threads.");

  m.def("usable_cpus", &usable_cpus, "CPUs this process may run on (its affinity mask).");

  m.def("fidelity", [](const PyBundle& b, const std::optional<std::vector<std::string>>& densities,
                       const std::optional<std::string>& reference, const py::dict& material, int modes,
                       long settle_steps, long fire_steps, const py::object& config) {
    FidelityOptions o;
    o.bundle = b.absolute_path();
    if (densities) o.densities = *densities;
    if (reference) o.reference = *reference;
    o.material = material_from(material, "material");
    o.modes = modes;
    o.settle_steps = settle_steps;
    o.fire_steps = fire_steps;
    if (!config.is_none()) o.sim = resolve_settings(config, std::nullopt);
    std::string text;
    {
      py::gil_scoped_release release;
      text = format_fidelity_json(measure_fidelity(o));
    }
    return py::module_::import("json").attr("loads")(text);
  }, py::arg("bundle"), py::arg("densities") = py::none(), py::arg("reference") = py::none(),
     py::arg("material") = py::dict(), py::arg("modes") = FidelityOptions{}.modes,
     py::arg("settle_steps") = FidelityOptions{}.settle_steps, py::arg("fire_steps") = FidelityOptions{}.fire_steps,
     py::arg("config") = py::none(),
     "How alike a bundle's densities behave, as `softgait-evolve fidelity --json` reports it (a dict): "
     "volume, settled height, each muscle fired alone on the ground and free, the free body's vibration modes.");

  // ---- run folders (softgait/__init__.py turns them into DataFrames)
  m.def("_run_files", [](const std::string& dir) {
    const RunFolder folder(dir);
    const RunData data = folder.data();  // checks log.csv and events.jsonl, finds the switches
    py::dict d;
    d["config"] = folder.config_file();
    d["best"] = folder.best_file();
    // The files' complete lines, for pandas (a running writer may have added some since the check).
    d["log_lines"] = complete_lines(read_file(folder.log_file()));
    d["event_lines"] = data.events.empty() ? std::vector<std::string>{} : complete_lines(read_file(folder.events_file()));
    std::error_code ec;
    const bool has_individuals = std::filesystem::exists(folder.individuals_file(), ec);
    d["individuals_lines"] = has_individuals ? complete_lines(read_file(folder.individuals_file())) : std::vector<std::string>{};
    d["genome_lines"] = has_individuals && std::filesystem::exists(folder.genomes_file(), ec)
                            ? complete_lines(read_file(folder.genomes_file())) : std::vector<std::string>{};
    py::list switches;
    for (const SwitchEvent& s : data.mesh_switches) {
      py::dict e;
      e["generation"] = s.generation;
      e["from"] = s.from;
      e["to"] = s.to;
      e["transfer_ratio"] = s.transfer_ratio;
      e["best_before"] = s.best_before;
      e["best_after"] = s.best_after;
      e["rank_correlation"] = s.rank_correlation;
      e["simulations_from"] = s.simulations_from;
      e["from_log"] = s.from_log;
      switches.append(e);
    }
    d["mesh_switches"] = switches;
    return d;
  }, py::arg("dir"));
}
