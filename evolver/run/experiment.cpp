#include "softgait/evolve/experiment.h"

#include <initializer_list>

#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"

namespace softgait::evolve {

namespace {

// The value of `key` among `choices` (each named by to_string), or `fallback` when absent; any
// other string is an error that lists the choices.
template <class T>
T parse_choice(json::Object& o, const std::string& key, T fallback, std::initializer_list<T> choices) {
  if (!o.has(key)) return fallback;
  const std::string s = o.string(key);
  std::string expected;
  size_t k = 0;
  for (T c : choices) {
    if (to_string(c) == s) return c;
    expected += std::string(k == 0 ? "" : k + 1 == choices.size() ? " or " : ", ") + "\"" + to_string(c) + "\"";
    ++k;
  }
  o.fail(key, "is \"" + s + "\", expected " + expected);
}

// muscle_model and the one key of its pull: muscle_strength (stiffness) or muscle_force (force).
void parse_muscles(json::Object& o, MuscleSettings& m) {
  m.model = parse_choice(o, "muscle_model", m.model, {MuscleModel::Stiffness, MuscleModel::Force});
  const bool force = m.model == MuscleModel::Force;
  const char* used = force ? "muscle_force" : "muscle_strength";
  const char* unused = force ? "muscle_strength" : "muscle_force";
  if (o.has(unused))
    o.fail(unused, std::string("is not used with muscle_model \"") + to_string(m.model) + "\" (expected " + used + ")");
  if (force)
    m.force = o.number_in("muscle_force", 0.0, 1e6, m.force);
  else
    m.strength = o.number_in("muscle_strength", 0.0, 10.0, m.strength);
}

}  // namespace

std::string to_string(LinearSolve l) {
  switch (l) {
    case LinearSolve::Cg: return "cg";
    case LinearSolve::Direct: return "direct";
    default: return "auto";
  }
}

ExperimentSettings parse_experiment(const std::string& text, const std::string& file) {
  const json::Json root = json::parse(text, file);
  json::Object o(root, file, "");
  ExperimentSettings out;
  EvolutionSettings& e = out.evolution;
  SimSettings& sim = out.sim;
  e.mode = parse_choice(o, "mode", e.mode, {Mode::Coevolution, Mode::Joint, Mode::GaitOnly, Mode::PropertiesOnly});
  e.seed = static_cast<std::uint64_t>(o.integer("seed", 0, (1LL << 53), static_cast<long long>(e.seed)));
  e.ga.population = static_cast<int>(o.integer("population", 2, 100000, e.ga.population));
  e.generations = o.integer("generations", 0, 100000000, e.generations);
  e.hours = o.number_in("hours", 0, 1e6, e.hours);
  e.generations_per_phase = static_cast<int>(o.integer("generations_per_phase", 1, 100000000, e.generations_per_phase));
  e.first_phase = parse_choice(o, "first_phase", e.first_phase, {Phase::Gait, Phase::Properties});
  e.ga.cull_fraction = o.number_in("cull_fraction", 0.0, 0.95, e.ga.cull_fraction);
  e.ga.mutation_scale = o.number_in("mutation_scale", 1e-6, 1.0, e.ga.mutation_scale);
  if (o.has("initial_properties")) {
    json::Object p = o.object("initial_properties");
    Material& m = e.initial_properties;
    for (const MaterialProperty& q : kMaterialProperties)
      m.*q.member = p.number_in(q.name, q.bounds.lo, q.bounds.hi, m.*q.member);
    p.finish();
  }
  if (o.has("schedule")) {
    const json::Json& s = o.at("schedule");
    if (!s.is_array() || s.empty()) o.fail("schedule", "expected a non-empty array of {density, start_generation}");
    e.schedule.clear();
    for (size_t i = 0; i < s.size(); ++i) {
      json::Object entry(s[i], file, json::item("schedule", i));
      ScheduleEntry se;
      se.density = entry.string("density");
      if (entry.has("start_hour") && entry.has("start_generation"))
        entry.fail("start_hour", "expected either start_generation or start_hour, not both");
      if (entry.has("start_hour")) {
        se.start_hour = entry.number_in("start_hour", 0, 1e6);
        se.start_generation = -1;
      } else {
        se.start_generation = entry.integer("start_generation", 0, 100000000);
      }
      entry.finish();
      if (i == 0 && !(se.start_generation == 0 || se.start_hour == 0))
        entry.fail(se.start_hour >= 0 ? "start_hour" : "start_generation", "expected 0 for the first density");
      if (i > 0) {
        const ScheduleEntry& prev = e.schedule.back();
        const bool hours = se.start_hour >= 0;
        if (hours != (prev.start_hour >= 0) && i > 1)
          entry.fail(hours ? "start_hour" : "start_generation",
                     "expected the same kind of start (generation or hour) as the entry before");
        if (hours ? se.start_hour <= std::max(prev.start_hour, 0.0)
                  : se.start_generation <= std::max(prev.start_generation, 0LL))
          entry.fail(hours ? "start_hour" : "start_generation", "expected a later start than the entry before");
      }
      e.schedule.push_back(se);
    }
  }
  sim.steps = o.integer("steps", kMinSteps, kMaxSteps, sim.steps);
  sim.dt = o.number_in("dt", 1e-5, 1.0, sim.dt);
  sim.substeps = static_cast<int>(o.integer("substeps", 1, 1000, sim.substeps));
  // Absent, the retry limit is the default or, for configs that raise substeps above it, substeps
  // (no retry); a value the user wrote below substeps is an error.
  if (!o.has("max_substeps")) sim.max_substeps = std::max(sim.max_substeps, sim.substeps);
  sim.max_substeps = static_cast<int>(o.integer("max_substeps", 0, 1000, sim.max_substeps));
  if (sim.max_substeps != 0 && sim.max_substeps < sim.substeps)
    o.fail("max_substeps", "is " + std::to_string(sim.max_substeps) + ", expected 0 (no retry) or at least substeps (" +
                               std::to_string(sim.substeps) + ")");
  sim.solver.linear = parse_choice(o, "linear_solver", sim.solver.linear, {LinearSolve::Auto, LinearSolve::Cg, LinearSolve::Direct});
  sim.elasticity = parse_choice(o, "elasticity", sim.elasticity, {Elasticity::Tet, Elasticity::NodalBlend});
  sim.axis_lock = o.boolean("axis_lock", sim.axis_lock);
  sim.ground_contact = parse_choice(o, "ground_contact", sim.ground_contact, {GroundContact::Coulomb, GroundContact::Bullet});
  sim.slope_deg = o.number_in("slope_deg", -60.0, 60.0, sim.slope_deg);
  sim.slope_ramp = o.number_in("slope_ramp", 0.0, 1e6, sim.slope_ramp);
  // Two switches of Bullet's contact, retired after commit 7eb9000 (on is now its only behaviour):
  // configs written before may hold them set true; false is refused.
  for (const char* retired : {"full_contact_correction", "contact_on_solved_velocity"})
    if (!o.boolean(retired, true))
      o.fail(retired, "false (Bullet's contact of the first recorded runs) was retired after commit 7eb9000, "
                      "expected true or no key (to reproduce such a run, build that commit)");
  parse_muscles(o, sim.muscles);
  if (o.has("divergence")) {
    json::Object d = o.object("divergence");
    DivergenceLimits& l = sim.limits;
    l.max_extent_ratio = d.number_in("max_extent_ratio", 1.0, 1e6, l.max_extent_ratio);
    l.max_depth_ratio = d.number_in("max_depth_ratio", 0.0, 1e6, l.max_depth_ratio);
    l.min_volume_ratio = d.number_in("min_volume_ratio", 0.0, 1.0, l.min_volume_ratio);
    l.max_inverted_fraction = d.number_in("max_inverted_fraction", 0.0, 1.0, l.max_inverted_fraction);
    l.min_com_height_ratio = d.number_in("min_com_height_ratio", 0.0, 1.0, l.min_com_height_ratio);
    l.max_speed = d.number_in("max_speed", 0.0, 1e9, l.max_speed);
    l.max_fall_g = d.number_in("max_fall_g", 0.0, 1e9, l.max_fall_g);
    d.finish();
  }
  o.finish();
  return out;
}

ExperimentSettings read_experiment(const std::string& path) { return parse_experiment(read_file(path), path); }

std::string format_experiment(const ExperimentSettings& s, const std::string& extra_json) {
  const EvolutionSettings& e = s.evolution;
  json::Json o = json::Json::object();
  o["mode"] = to_string(e.mode);
  o["seed"] = e.seed;
  o["population"] = e.ga.population;
  o["generations"] = e.generations;
  o["hours"] = e.hours;
  o["generations_per_phase"] = e.generations_per_phase;
  o["first_phase"] = to_string(e.first_phase);
  o["cull_fraction"] = e.ga.cull_fraction;
  o["mutation_scale"] = e.ga.mutation_scale;
  json::Json initial = json::Json::object();
  for (const MaterialProperty& q : kMaterialProperties) initial[q.name] = e.initial_properties.*q.member;
  o["initial_properties"] = initial;
  json::Json schedule = json::Json::array();
  for (const ScheduleEntry& se : e.schedule) {
    json::Json entry = json::Json::object();
    entry["density"] = se.density;
    if (se.start_hour >= 0)
      entry["start_hour"] = se.start_hour;
    else
      entry["start_generation"] = se.start_generation;
    schedule.push_back(entry);
  }
  o["schedule"] = schedule;
  o["steps"] = s.sim.steps;
  o["dt"] = s.sim.dt;
  o["substeps"] = s.sim.substeps;
  o["max_substeps"] = s.sim.max_substeps;
  o["linear_solver"] = to_string(s.sim.solver.linear);
  o["elasticity"] = to_string(s.sim.elasticity);
  o["axis_lock"] = s.sim.axis_lock;
  o["ground_contact"] = to_string(s.sim.ground_contact);
  o["slope_deg"] = s.sim.slope_deg;
  o["slope_ramp"] = s.sim.slope_ramp;
  o["muscle_model"] = to_string(s.sim.muscles.model);
  if (s.sim.muscles.model == MuscleModel::Force)
    o["muscle_force"] = s.sim.muscles.force;
  else
    o["muscle_strength"] = s.sim.muscles.strength;
  const DivergenceLimits& l = s.sim.limits;
  o["divergence"] = {{"max_extent_ratio", l.max_extent_ratio},         {"max_depth_ratio", l.max_depth_ratio},
                     {"min_volume_ratio", l.min_volume_ratio},         {"max_inverted_fraction", l.max_inverted_fraction},
                     {"min_com_height_ratio", l.min_com_height_ratio}, {"max_speed", l.max_speed},
                     {"max_fall_g", l.max_fall_g}};
  if (!extra_json.empty()) {
    const json::Json extra = json::parse(extra_json, "experiment extra fields");
    for (const auto& [k, v] : extra.items()) o[k] = v;
  }
  return json::dump(o);
}

ExperimentSettings apply_overrides(const ExperimentSettings& settings, const Overrides& o) {
  if (!o.seed && !o.generations && !o.steps && !o.hours) return settings;
  json::Json j = json::parse(format_experiment(settings), "settings");
  if (o.seed) j["seed"] = *o.seed;
  if (o.generations) j["generations"] = *o.generations;
  if (o.hours) j["hours"] = *o.hours;
  if (o.steps) j["steps"] = *o.steps;
  const ExperimentSettings checked = parse_experiment(j.dump(), o.source);
  ExperimentSettings out = settings;  // what the experiment JSON does not hold stays as it was
  out.evolution.seed = checked.evolution.seed;
  out.evolution.generations = checked.evolution.generations;
  out.evolution.hours = checked.evolution.hours;
  out.sim.steps = checked.sim.steps;
  return out;
}

}  // namespace softgait::evolve
