#include "checkpoint.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/evolve/run_folder.h"

namespace softgait::evolve {

namespace fs = std::filesystem;
using json::Json;

namespace {

// The version 2 header, byte for byte: a JSON object whose last member is the state, so the file
// stays plain JSON (jq, json::read) while the state's exact bytes can be cut out and hashed.
constexpr const char* kMagic = "{\"format\":\"softgait-checkpoint\",\"version\":";
constexpr int kVersion = 2;

// JSON has no NaN or infinity (nlohmann writes null); a diverged simulation's distance can be NaN.
Json num(double v) {
  if (std::isfinite(v)) return v;
  return std::isnan(v) ? "nan" : v > 0 ? "inf" : "-inf";
}

Json gait_json(const Gait& gait) {
  Json a = Json::array();
  for (const MuscleWave& w : gait) a.push_back(Json::array({num(w.period), num(w.duty), num(w.phase)}));
  return a;
}
Json material_json(const Material& m) {
  Json a = Json::array();
  for (const MaterialProperty& p : kMaterialProperties) a.push_back(num(m.*p.member));
  return a;
}
Json individual_json(const Individual& ind) {
  Json o = Json::object();
  o["id"] = ind.id;
  o["gait"] = gait_json(ind.gait);
  o["properties"] = material_json(ind.properties);
  o["fitness"] = num(ind.fitness);
  o["evaluated"] = ind.evaluated;
  if (ind.parent_a >= 0) o["parents"] = Json::array({ind.parent_a, ind.parent_b});
  return o;
}
Json population_json(const Population& p) {
  Json o = Json::object();
  o["next_id"] = p.next_id;
  Json m = Json::array();
  for (const Individual& ind : p.members) m.push_back(individual_json(ind));
  o["members"] = m;
  o["best"] = individual_json(p.best);
  return o;
}

// A checkpoint is our own output: a reader that throws on any surprise, naming the element.
struct Reader {
  std::string file;
  [[noreturn]] void fail(const std::string& where, const std::string& what) const { throw Error(file, 0, where + ": " + what); }
  double number(const Json& v, const std::string& where) const {
    if (v.is_number()) return v.get<double>();
    if (v.is_string()) {
      const std::string s = v.get<std::string>();
      if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
      if (s == "inf") return std::numeric_limits<double>::infinity();
      if (s == "-inf") return -std::numeric_limits<double>::infinity();
    }
    fail(where, "expected a number (or \"nan\", \"inf\", \"-inf\")");
  }
  const Json& array(const Json& v, const std::string& where) const {
    if (!v.is_array()) fail(where, "expected an array");
    return v;
  }
  Gait gait(const Json& v, const std::string& where) const {
    Gait g;
    const Json& a = array(v, where);
    for (size_t i = 0; i < a.size(); ++i) {
      const std::string w_where = json::item(where, i);
      const Json& w = array(a[i], w_where);
      if (w.size() != 3) fail(w_where, "expected [period, duty, phase]");
      g.push_back({number(w[0], w_where), number(w[1], w_where), number(w[2], w_where)});
    }
    return g;
  }
  Material material(const Json& v, const std::string& where) const {
    const Json& a = array(v, where);
    if (a.size() != std::size(kMaterialProperties)) {
      std::string names;
      for (const MaterialProperty& p : kMaterialProperties) names += std::string(names.empty() ? "" : ", ") + p.name;
      fail(where, "expected [" + names + "]");
    }
    Material m;
    for (size_t k = 0; k < a.size(); ++k) m.*kMaterialProperties[k].member = number(a[k], where);
    return m;
  }
  Individual individual(const Json& v, const std::string& where) const {
    json::Object o(v, file, where);
    Individual ind;
    ind.id = o.integer("id", 0, 1LL << 55);
    ind.gait = gait(o.at("gait"), o.where("gait"));
    ind.properties = material(o.at("properties"), o.where("properties"));
    ind.fitness = number(o.at("fitness"), o.where("fitness"));
    ind.evaluated = o.boolean("evaluated", false);
    if (o.has("parents")) {  // absent: drawn at random, or written before parents were recorded
      const Json& a = array(o.at("parents"), o.where("parents"));
      if (a.size() != 2) fail(o.where("parents"), "expected [parent_a, parent_b]");
      for (size_t k = 0; k < 2; ++k) {
        if (!a[k].is_number_integer() || a[k].get<long long>() < 0 || a[k].get<long long>() >= ind.id)
          fail(json::item(o.where("parents"), k), "expected the id of an earlier member");
        (k == 0 ? ind.parent_a : ind.parent_b) = a[k].get<long long>();
      }
    }
    o.finish();
    return ind;
  }
  void population(json::Object& parent, const std::string& key, Population& p) const {
    json::Object o = parent.object(key);
    p.next_id = o.integer("next_id", 0, 1LL << 55);
    const Json& m = array(o.at("members"), o.where("members"));
    p.members.clear();
    for (size_t i = 0; i < m.size(); ++i) p.members.push_back(individual(m[i], json::item(o.where("members"), i)));
    p.best = individual(o.at("best"), o.where("best"));
    o.finish();
  }
};

Json state_json(const EvolutionState& s, const std::string& bundle_hash) {
  Json o = Json::object();
  o["bundle_hash"] = bundle_hash;
  o["generation"] = s.generation;
  o["density"] = s.density;
  o["elapsed_seconds"] = num(s.elapsed_seconds);
  o["simulations"] = s.simulations;
  // Every random draw comes from a stream seeded by (run seed, generation, id, purpose), so the
  // generation counter is the whole RNG state: nothing else is carried between generations.
  o["rng"] = "streams derived from (seed, generation, individual id, purpose); no carried state";
  o["populations"] = {{"gait", population_json(s.gaits)},
                      {"properties", population_json(s.properties)},
                      {"joint", population_json(s.joint)}};
  o["partner"] = {{"gait", gait_json(s.partner.gait)}, {"properties", material_json(s.partner.properties)}};
  Json best = Json::object();
  best["valid"] = s.best.valid;
  best["gait"] = gait_json(s.best.gait);
  best["properties"] = material_json(s.best.properties);
  best["fitness"] = num(s.best.fitness);
  best["density"] = s.best.density;
  best["generation"] = s.best.generation;
  o["best"] = best;
  Json cache = Json::array();
  for (const auto& [key, e] : s.cache)
    cache.push_back(Json::array({key, num(e.fitness), num(e.distance), e.diverged, e.reason}));
  o["cache"] = cache;
  return o;
}

// The state's members, from an object (a version 2 "state", or a version 1 file's top level whose
// format and version were read already).
EvolutionState parse_state(json::Object& o, const Reader& r, const std::string& bundle_hash) {
  if (o.string("bundle_hash") != bundle_hash)
    o.fail("bundle_hash", "does not match the bundle's hash " + bundle_hash + ", expected the run's bundle");
  o.string("rng");
  EvolutionState s;
  s.generation = o.integer("generation", 0, 1LL << 55);
  s.density = o.string("density");
  s.elapsed_seconds = r.number(o.at("elapsed_seconds"), o.where("elapsed_seconds"));
  s.simulations = o.integer("simulations", 0, 1LL << 55);
  json::Object pops = o.object("populations");
  s.gaits.genes = GeneSet::Gait;
  s.properties.genes = GeneSet::Properties;
  s.joint.genes = GeneSet::Both;
  r.population(pops, "gait", s.gaits);
  r.population(pops, "properties", s.properties);
  r.population(pops, "joint", s.joint);
  pops.finish();
  json::Object partner = o.object("partner");
  s.partner.gait = r.gait(partner.at("gait"), partner.where("gait"));
  s.partner.properties = r.material(partner.at("properties"), partner.where("properties"));
  partner.finish();
  json::Object best = o.object("best");
  s.best.valid = best.boolean("valid", false);
  s.best.gait = r.gait(best.at("gait"), best.where("gait"));
  s.best.properties = r.material(best.at("properties"), best.where("properties"));
  s.best.fitness = r.number(best.at("fitness"), best.where("fitness"));
  s.best.density = best.string("density");
  s.best.generation = best.integer("generation", 0, 1LL << 55);
  best.finish();
  const std::string cache_where = o.where("cache");
  const Json& cache = r.array(o.at("cache"), cache_where);
  for (size_t i = 0; i < cache.size(); ++i) {
    const Json& c = cache[i];
    const std::string where = json::item(cache_where, i);
    if (!c.is_array() || c.size() != 5 || !c[0].is_string() || !c[3].is_boolean() || !c[4].is_string())
      r.fail(where, "expected [key, fitness, distance, diverged, reason]");
    Evaluation e;
    e.fitness = r.number(c[1], where);
    e.distance = r.number(c[2], where);
    e.diverged = c[3].get<bool>();
    e.reason = c[4].get<std::string>();
    s.cache[c[0].get<std::string>()] = e;
  }
  o.finish();
  return s;
}

// Reads the fixed header fields in order; any difference is damage (or not a checkpoint).
struct HeaderCursor {
  const std::string& text;
  const std::string& file;
  size_t pos = 0;
  [[noreturn]] void fail(const std::string& what) const {
    throw Error(file, 0, "damaged checkpoint header at byte " + std::to_string(pos) + ": " + what);
  }
  void literal(const std::string& s) {
    if (text.compare(pos, s.size(), s) != 0) fail("expected " + s);
    pos += s.size();
  }
  unsigned long long integer(const std::string& name) {
    const size_t start = pos;
    unsigned long long v = 0;
    while (pos < text.size() && text[pos] >= '0' && text[pos] <= '9' && pos - start < 18)
      v = v * 10 + static_cast<unsigned>(text[pos++] - '0');
    if (pos == start) fail("expected the " + name + " as a decimal integer");
    return v;
  }
  std::string hex16() {
    if (pos + 16 > text.size()) fail("expected a 16-digit hex checksum");
    const std::string h = text.substr(pos, 16);
    for (char c : h)
      if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) fail("expected a 16-digit hex checksum");
    pos += 16;
    return h;
  }
};

void sync_directory(const std::string& dir) {
  // Makes the renames durable (power loss); a failure here loses nothing a kill would not.
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

std::string describe(const std::exception& e) { return e.what(); }

}  // namespace

std::string format_checkpoint(const EvolutionState& s, const std::string& bundle_hash) {
  const std::string body = state_json(s, bundle_hash).dump();
  return std::string(kMagic) + std::to_string(kVersion) + ",\"generation\":" + std::to_string(s.generation) +
         ",\"length\":" + std::to_string(body.size()) + ",\"fnv1a64\":\"" + content_hash(body) + "\",\"state\":" +
         body + "}\n";
}

EvolutionState parse_checkpoint(const std::string& text, const std::string& file, const std::string& bundle_hash) {
  Reader r{file};
  HeaderCursor h{text, file};
  h.literal(kMagic);
  const unsigned long long version = h.integer("version");
  if (version == 1) {
    // Version 1 (before the checksum): the state's members at the top level, no integrity check.
    const Json root = json::parse(text, file);
    json::Object o(root, file, "");
    o.string("format");
    o.integer("version", 1, 1);
    return parse_state(o, r, bundle_hash);
  }
  if (version != kVersion)
    throw Error(file, 0, "checkpoint version " + std::to_string(version) + ", expected 1 or 2 (written by a newer softgait?)");
  h.literal(",\"generation\":");
  const unsigned long long generation = h.integer("generation");
  h.literal(",\"length\":");
  const unsigned long long length = h.integer("length");
  h.literal(",\"fnv1a64\":\"");
  const std::string hash = h.hex16();
  h.literal("\",\"state\":");
  const size_t available = text.size() - h.pos;
  if (available < length + 2)
    throw Error(file, 0, "truncated checkpoint: " + std::to_string(text.size()) + " bytes, expected " +
                             std::to_string(h.pos + length + 2));
  const std::string body = text.substr(h.pos, length);
  if (text.compare(h.pos + length, std::string::npos, "}\n") != 0)
    throw Error(file, 0, "damaged checkpoint: expected \"}\\n\" right after the " + std::to_string(length) +
                             "-byte state, and nothing after it");
  const std::string actual = content_hash(body);
  if (actual != hash) throw Error(file, 0, "damaged checkpoint: state hashes to " + actual + ", header says " + hash);
  const Json state = json::parse(body, file);
  json::Object o(state, file, "state");
  EvolutionState s = parse_state(o, r, bundle_hash);
  if (static_cast<unsigned long long>(s.generation) != generation)
    throw Error(file, 0, "damaged checkpoint: header generation " + std::to_string(generation) +
                             " differs from the state's " + std::to_string(s.generation));
  return s;
}

void write_checkpoint(const std::string& dir, const EvolutionState& state, const std::string& bundle_hash) {
  const RunFolder folder(dir);
  const std::string current = folder.checkpoint_file(), prev = folder.previous_checkpoint_file();
  const std::string next = current + ".new", prev_link = prev + ".new";
  // 1. The new checkpoint, complete and fsynced, beside the current one: a full disk or a kill
  //    here leaves checkpoint.json and checkpoint.prev.json as they were.
  try {
    write_file_atomic(next, format_checkpoint(state, bundle_hash));
  } catch (const Error& e) {
    throw Error(current, 0, std::string("cannot write the new checkpoint (") + e.what() +
                                "); the previous checkpoint is kept, resume once there is space");
  }
  // 2. checkpoint.prev.json := checkpoint.json through a hard link, so checkpoint.json never
  //    disappears; 3. rename the new one over checkpoint.json. Each step is one atomic rename.
  std::error_code ec;
  if (fs::exists(current, ec)) {
    ::unlink(prev_link.c_str());
    if (::link(current.c_str(), prev_link.c_str()) == 0) {
      if (::rename(prev_link.c_str(), prev.c_str()) != 0)
        throw Error(prev, 0, std::string("cannot rename into place: ") + std::strerror(errno));
    } else if (::rename(current.c_str(), prev.c_str()) != 0) {  // no hard links on this file system
      throw Error(current, 0, "cannot keep it as " + fs::path(prev).filename().string() + ": " + std::strerror(errno));
    }
  }
  if (::rename(next.c_str(), current.c_str()) != 0)
    throw Error(current, 0, std::string("cannot rename into place: ") + std::strerror(errno));
  sync_directory(dir);
}

LoadedCheckpoint load_checkpoint(const std::string& dir, const std::string& bundle_hash) {
  const RunFolder folder(dir);
  const std::string current = folder.checkpoint_file(), prev = folder.previous_checkpoint_file();
  std::error_code ec;
  const bool have_current = fs::exists(current, ec), have_prev = fs::exists(prev, ec);
  LoadedCheckpoint out;
  if (!have_current && !have_prev) {
    out.found = false;
    out.warning = dir + ": no checkpoint yet (stopped during generation 0), starting from generation 0";
    return out;
  }
  std::string current_error = "missing";
  if (have_current) {
    try {
      out.state = parse_checkpoint(read_file(current), current, bundle_hash);
      out.file = current;
      return out;
    } catch (const std::exception& e) {
      current_error = describe(e);
    }
  }
  std::string prev_error = "missing";
  if (have_prev) {
    try {
      out.state = parse_checkpoint(read_file(prev), prev, bundle_hash);
      out.file = prev;
      const std::string resuming = "resuming from " + fs::path(prev).filename().string() + " (generation " +
                                   std::to_string(out.state.generation) + ")";
      out.warning = current_error == "missing" ? current + ": missing, " + resuming : current_error + "; " + resuming;
      return out;
    } catch (const std::exception& e) {
      prev_error = describe(e);
    }
  }
  if (current_error == "missing") current_error = current + ": missing";
  if (prev_error == "missing") prev_error = prev + ": missing";
  throw Error("no readable checkpoint: " + current_error + "; " + prev_error);
}

void remove_stale_temporaries(const std::string& dir) {
  // write_checkpoint's temporaries: the file names of RunFolder's checkpoints with ".new".
  const RunFolder folder(dir);
  const std::string new_checkpoint = fs::path(folder.checkpoint_file()).filename().string() + ".new";
  const std::string new_prev_link = fs::path(folder.previous_checkpoint_file()).filename().string() + ".new";
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    const size_t tmp = name.rfind(".tmp-");
    const bool pid_tmp = tmp != std::string::npos && tmp + 5 < name.size() &&
                         name.find_first_not_of("0123456789", tmp + 5) == std::string::npos;
    const bool new_file = name == new_checkpoint || name == new_prev_link;
    if ((pid_tmp || new_file) && e.is_regular_file(ec)) fs::remove(e.path(), ec);
  }
}

}  // namespace softgait::evolve
