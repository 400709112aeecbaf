#include "softgait/evolve/genome.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <sstream>

#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"

namespace softgait::evolve {

namespace {

// Reflect x into [lo, hi] (a mutation step past a bound bounces back rather than piling up there).
double reflect(double x, double lo, double hi) {
  const double w = hi - lo;
  if (w <= 0) return lo;
  double t = std::fmod(x - lo, 2 * w);
  if (t < 0) t += 2 * w;
  return t <= w ? lo + t : lo + 2 * w - t;
}


// The shortest decimal that reads back as v (0.99, not 0.98999999999999999).
std::string num(double v) {
  char buf[32];
  const std::to_chars_result r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

}  // namespace

Gait random_gait(Rng& rng, size_t muscle_count) {
  Gait gait(muscle_count);
  for (MuscleWave& w : gait) {
    w.period = rng.uniform(kPeriodRange.lo, kPeriodRange.hi);
    w.duty = rng.uniform(kDutyRange.lo, kDutyRange.hi);
    w.phase = rng.uniform(0.0, w.period);
  }
  return gait;
}

Material random_material(Rng& rng) {
  Material m;
  for (const MaterialProperty& p : kMaterialProperties) m.*p.member = rng.uniform(p.bounds.lo, p.bounds.hi);
  return m;
}

void mutate(Rng& rng, Gait* gait, Material* properties, double scale) {
  const size_t gait_genes = gait ? 3 * gait->size() : 0;
  const size_t genes = gait_genes + (properties ? std::size(kMaterialProperties) : 0);
  if (genes == 0) return;
  const size_t g = rng.index(genes);
  if (g < gait_genes) {
    MuscleWave& w = (*gait)[g / 3];
    switch (g % 3) {
      case 0: {
        // Keep the phase at the same fraction of the period.
        const double fraction = w.phase / w.period;
        w.period = reflect(w.period + rng.normal() * scale * (kPeriodRange.hi - kPeriodRange.lo), kPeriodRange.lo,
                           kPeriodRange.hi);
        w.phase = std::min(fraction * w.period, std::nextafter(w.period, 0.0));
        break;
      }
      case 1:
        w.duty = reflect(w.duty + rng.normal() * scale * (kDutyRange.hi - kDutyRange.lo), kDutyRange.lo, kDutyRange.hi);
        break;
      default: {
        // The phase is circular: wrap it.
        double p = std::fmod(w.phase + rng.normal() * scale * w.period, w.period);
        if (p < 0) p += w.period;
        w.phase = p >= w.period ? 0.0 : p;
        break;
      }
    }
  } else {
    const MaterialProperty& p = kMaterialProperties[g - gait_genes];
    double& v = properties->*p.member;
    v = reflect(v + rng.normal() * scale * (p.bounds.hi - p.bounds.lo), p.bounds.lo, p.bounds.hi);
  }
}

Gait crossover(Rng& rng, const Gait& a, const Gait& b) {
  Gait child(a.size());
  for (size_t i = 0; i < a.size(); ++i) child[i] = (rng.uniform() < 0.5 || i >= b.size()) ? a[i] : b[i];
  return child;
}

Material crossover(Rng& rng, const Material& a, const Material& b) {
  Material child = a;
  for (const MaterialProperty& p : kMaterialProperties)
    if (rng.uniform() >= 0.5) child.*p.member = b.*p.member;
  return child;
}

void check_bounds(const Gait& gait, const Material& properties, const std::vector<std::string>& muscles,
                  const std::string& file) {
  auto fail = [&](const std::string& element, double v, const std::string& expected) {
    throw Error(file, 0, element + ": " + num(v) + " is out of bounds, expected " + expected);
  };
  auto range = [](Range r) { return "[" + num(r.lo) + ", " + num(r.hi) + "]"; };
  for (size_t i = 0; i < gait.size(); ++i) {
    const std::string name = "gait[" + std::to_string(i) + "]" +
                             (i < muscles.size() ? " (muscle \"" + muscles[i] + "\")" : std::string());
    const MuscleWave& w = gait[i];
    if (!(w.period >= kPeriodRange.lo && w.period <= kPeriodRange.hi))
      fail(name + ".period", w.period, "a period in " + range(kPeriodRange) + " s");
    if (!(w.duty >= kDutyRange.lo && w.duty <= kDutyRange.hi))
      fail(name + ".duty", w.duty, "a duty in " + range(kDutyRange));
    if (!(w.phase >= 0 && w.phase < w.period)) fail(name + ".phase", w.phase, "a phase in [0, period) s");
  }
  for (const MaterialProperty& p : kMaterialProperties) {
    const double v = properties.*p.member;
    if (!(v >= p.bounds.lo && v <= p.bounds.hi))
      fail(std::string("properties.") + p.name, v, "a value in " + range(p.bounds));
  }
}

void check_genome(const Genome& genome, const std::vector<std::string>& expected, const std::string& file) {
  if (genome.muscles.size() != genome.gait.size())
    throw Error(file, 0, "gait: " + std::to_string(genome.gait.size()) + " muscle waves for " +
                             std::to_string(genome.muscles.size()) + " muscle names, expected one wave per muscle");
  if (!expected.empty() && genome.gait.size() != expected.size())
    throw Error(file, 0, "gait: has " + std::to_string(genome.gait.size()) + " muscle waves, expected " +
                             std::to_string(expected.size()) + " (one per muscle of the bundle)");
  for (size_t i = 0; i < expected.size(); ++i)
    if (genome.muscles[i] != expected[i])
      throw Error(file, 0, json::item("gait", i) + ".muscle: is \"" + genome.muscles[i] + "\", expected \"" +
                               expected[i] + "\" (the bundle's muscle " + std::to_string(i) + ")");
  check_bounds(genome.gait, genome.properties, genome.muscles, file);
}

std::string format_genome(const Genome& genome, const std::string& extra_json) {
  json::Json out = json::Json::object();
  out["format"] = "softgait-genome";
  out["version"] = 1;
  json::Json gait = json::Json::array();
  for (size_t i = 0; i < genome.gait.size(); ++i) {
    json::Json w = json::Json::object();
    w["muscle"] = i < genome.muscles.size() ? genome.muscles[i] : std::string();
    w["period"] = genome.gait[i].period;
    w["duty"] = genome.gait[i].duty;
    w["phase"] = genome.gait[i].phase;
    gait.push_back(w);
  }
  out["gait"] = gait;
  json::Json p = json::Json::object();
  for (const MaterialProperty& m : kMaterialProperties) p[m.name] = genome.properties.*m.member;
  out["properties"] = p;
  if (!extra_json.empty()) {
    const json::Json extra = json::parse(extra_json, "genome extra fields");
    for (const auto& [k, v] : extra.items()) out[k] = v;
  }
  return json::dump(out);
}

Genome parse_genome(const std::string& text, const std::string& file, const std::vector<std::string>& expected) {
  const json::Json root = json::parse(text, file);
  json::Object top(root, file, "");
  if (top.string("format") != "softgait-genome") top.fail("format", "expected \"softgait-genome\"");
  top.integer("version", 1, 1);
  // Fields best.json and eval add; read so finish() accepts them.
  if (top.has("fitness")) top.number("fitness");
  if (top.has("distance")) top.number("distance");
  if (top.has("density")) top.string("density");
  if (top.has("generation")) top.integer("generation", 0, 1LL << 60);
  if (top.has("status")) top.string("status");
  const std::string hash = top.has("genome") ? top.string("genome") : std::string();  // a genomes.jsonl line's
  Genome g;
  const json::Json& gait = top.at("gait");
  if (!gait.is_array()) top.fail("gait", "expected an array of muscle waves");
  for (size_t i = 0; i < gait.size(); ++i) {
    json::Object w(gait[i], file, json::item("gait", i));
    const std::string name = w.string("muscle");
    MuscleWave wave;
    wave.period = w.number("period");
    wave.duty = w.number("duty");
    wave.phase = w.number("phase");
    w.finish();
    g.muscles.push_back(name);
    g.gait.push_back(wave);
  }
  json::Object p = top.object("properties");
  for (const MaterialProperty& m : kMaterialProperties) g.properties.*m.member = p.number(m.name);
  p.finish();
  top.finish();
  if (!hash.empty() && hash != genome_hash(g.gait, g.properties))
    top.fail("genome", "is " + hash + ", but the genes hash to " + genome_hash(g.gait, g.properties) +
                           ", expected the hash of these genes");
  check_genome(g, expected, file);
  return g;
}

Genome read_genome(const std::string& path, const std::vector<std::string>& expected) {
  return parse_genome(read_file(path, 16LL << 20), path, expected);
}

std::string genome_key(const Gait& gait, const Material& properties, const std::string& density) {
  std::string bytes = density;
  bytes.push_back('\0');
  auto add = [&](double v) {
    char b[sizeof v];
    std::memcpy(b, &v, sizeof v);
    bytes.append(b, sizeof v);
  };
  for (const MuscleWave& w : gait) {
    add(w.period);
    add(w.duty);
    add(w.phase);
  }
  for (const MaterialProperty& p : kMaterialProperties) add(properties.*p.member);
  // Two independent 64-bit hashes (of the bytes and of their reverse) make collisions negligible.
  std::string reversed(bytes.rbegin(), bytes.rend());
  return density + ":" + content_hash(bytes) + content_hash(reversed);
}

std::string genome_hash(const Gait& gait, const Material& properties) { return genome_key(gait, properties, "").substr(1); }

std::vector<GeneInfo> gene_layout(const std::vector<std::string>& muscles, GeneScale scale) {
  const bool unit = scale == GeneScale::Unit;
  const auto gene = [&](std::string name, const char* physical_unit, Range r) {
    return unit ? GeneInfo{std::move(name), "", 0.0, 1.0} : GeneInfo{std::move(name), physical_unit, r.lo, r.hi};
  };
  std::vector<GeneInfo> genes;
  for (const std::string& m : muscles) {
    genes.push_back(gene(m + ".period", "s", kPeriodRange));
    genes.push_back(gene(m + ".duty", "", kDutyRange));
    genes.push_back(gene(m + ".phase", "s", Range{0.0, kPeriodRange.hi}));
  }
  for (const MaterialProperty& p : kMaterialProperties) genes.push_back(gene(p.name, p.unit, p.bounds));
  return genes;
}

std::vector<double> to_vector(const Genome& genome, GeneScale scale) {
  const bool unit = scale == GeneScale::Unit;
  const auto encode = [&](double v, Range r) { return unit ? (v - r.lo) / (r.hi - r.lo) : v; };
  std::vector<double> v;
  for (const MuscleWave& w : genome.gait) {
    v.push_back(encode(w.period, kPeriodRange));
    v.push_back(encode(w.duty, kDutyRange));
    v.push_back(unit ? w.phase / w.period : w.phase);
  }
  for (const MaterialProperty& p : kMaterialProperties) v.push_back(encode(genome.properties.*p.member, p.bounds));
  return v;
}

Genome from_vector(const std::vector<double>& genes, const std::vector<std::string>& muscles, GeneScale scale) {
  const std::vector<GeneInfo> layout = gene_layout(muscles, scale);
  if (genes.size() != layout.size())
    throw Error("gene vector: " + std::to_string(genes.size()) + " genes, expected " + std::to_string(layout.size()) +
                " (3 per muscle for " + std::to_string(muscles.size()) + " muscles, then " +
                std::to_string(std::size(kMaterialProperties)) + " properties)");
  for (size_t i = 0; i < genes.size(); ++i)
    if (!(genes[i] >= layout[i].lo && genes[i] <= layout[i].hi))
      throw Error("gene vector: gene " + std::to_string(i) + " (" + layout[i].name + "): " + num(genes[i]) +
                  " is out of bounds, expected a value in [" + num(layout[i].lo) + ", " + num(layout[i].hi) + "]");
  const bool unit = scale == GeneScale::Unit;
  // Clamped: lo + 1 (hi - lo) can round past hi.
  const auto decode = [&](double v, Range r) { return unit ? std::clamp(r.lo + v * (r.hi - r.lo), r.lo, r.hi) : v; };
  Genome g;
  g.muscles = muscles;
  g.gait.resize(muscles.size());
  for (size_t m = 0; m < muscles.size(); ++m) {
    MuscleWave& w = g.gait[m];
    w.period = decode(genes[3 * m], kPeriodRange);
    w.duty = decode(genes[3 * m + 1], kDutyRange);
    const double phase = unit ? genes[3 * m + 2] * w.period : std::fmod(genes[3 * m + 2], w.period);
    w.phase = phase < w.period ? phase : 0.0;  // a whole period is the same wave as none
  }
  size_t i = 3 * muscles.size();
  for (const MaterialProperty& p : kMaterialProperties) g.properties.*p.member = decode(genes[i++], p.bounds);
  check_bounds(g.gait, g.properties, g.muscles, "gene vector");
  return g;
}

}  // namespace softgait::evolve
