// Genome: bounds of random draws and mutations, crossover, the genome file and its errors.
#include "test_util.h"
#include "softgait/evolve/genome.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <set>
#include <sstream>

#include "softgait/error.h"
#include "softgait/file_io.h"

using namespace softgait;
using namespace softgait::evolve;

namespace {

bool in(double v, Range r) { return v >= r.lo && v <= r.hi; }

void expect_in_bounds(const Gait& gait, const Material& m) {
  for (const MuscleWave& w : gait) {
    EXPECT_TRUE(in(w.period, kPeriodRange)) << w.period;
    EXPECT_TRUE(in(w.duty, kDutyRange)) << w.duty;
    EXPECT_GE(w.phase, 0.0);
    EXPECT_LT(w.phase, w.period);
  }
  EXPECT_TRUE(in(m.shear_modulus, kShearModulusRange));
  EXPECT_TRUE(in(m.poisson_ratio, kPoissonRatioRange));
  EXPECT_TRUE(in(m.damping, kDampingRange));
  EXPECT_TRUE(in(m.friction, kFrictionRange));
}

Genome sample_genome() {
  Rng rng(7, 0, 0, RngPurpose::Initial);
  Genome g;
  g.muscles = {"a", "b", "c"};
  g.gait = random_gait(rng, 3);
  g.properties = random_material(rng);
  return g;
}

}  // namespace

TEST(Rng, SameTupleSameStreamOtherTupleOtherStream) {
  Rng a(1, 2, 3, RngPurpose::Breed), b(1, 2, 3, RngPurpose::Breed), c(1, 2, 4, RngPurpose::Breed),
      d(1, 2, 3, RngPurpose::Initial);
  const double x = a.uniform();
  EXPECT_EQ(x, b.uniform());
  EXPECT_NE(x, c.uniform());
  EXPECT_NE(x, d.uniform());
}

TEST(Rng, DrawsHaveTheirDistributions) {
  Rng rng(42, 0, 0, RngPurpose::Initial);
  const int n = 20000;
  double sum = 0, sum2 = 0, usum = 0;
  std::vector<int> bins(5, 0);
  for (int i = 0; i < n; ++i) {
    const double z = rng.normal();
    sum += z;
    sum2 += z * z;
    const double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    usum += u;
    ++bins[rng.index(5)];
  }
  EXPECT_NEAR(sum / n, 0.0, 0.03);
  EXPECT_NEAR(sum2 / n, 1.0, 0.05);
  EXPECT_NEAR(usum / n, 0.5, 0.01);
  for (int b : bins) EXPECT_NEAR(b, n / 5, n / 50);
}

TEST(Genome, RandomDrawsAndMutationsStayInBounds) {
  Rng rng(3, 0, 0, RngPurpose::Initial);
  Gait gait = random_gait(rng, 16);
  Material m = random_material(rng);
  expect_in_bounds(gait, m);
  // Large steps hit the bounds often: reflection must keep every gene inside.
  for (int i = 0; i < 5000; ++i) {
    mutate(rng, &gait, &m, 1.0);
    if (i % 50 == 0) expect_in_bounds(gait, m);
  }
  expect_in_bounds(gait, m);
}

TEST(Genome, MutationChangesExactlyOneGene) {
  Rng rng(5, 0, 0, RngPurpose::Initial);
  const Gait gait = random_gait(rng, 4);
  const Material m = random_material(rng);
  std::set<int> changed_genes;
  for (int trial = 0; trial < 200; ++trial) {
    Gait g = gait;
    Material p = m;
    mutate(rng, &g, &p, 0.1);
    int changed = 0;
    for (size_t i = 0; i < g.size(); ++i) {
      // A period change carries the phase with it (same fraction of the period): one gene.
      const bool period = g[i].period != gait[i].period;
      if (period) {
        ++changed;
        changed_genes.insert(static_cast<int>(3 * i));
        EXPECT_NEAR(g[i].phase / g[i].period, gait[i].phase / gait[i].period, 1e-12);
      }
      if (g[i].duty != gait[i].duty) ++changed, changed_genes.insert(static_cast<int>(3 * i + 1));
      if (!period && g[i].phase != gait[i].phase) ++changed, changed_genes.insert(static_cast<int>(3 * i + 2));
    }
    changed += (p.shear_modulus != m.shear_modulus) + (p.poisson_ratio != m.poisson_ratio) +
               (p.damping != m.damping) + (p.friction != m.friction);
    EXPECT_EQ(changed, 1);
  }
  EXPECT_GE(changed_genes.size(), 10u);  // the gene is drawn from all 12 gait genes (and 4 properties)
}

TEST(Genome, CrossoverTakesEachGeneFromAParent) {
  Rng rng(9, 0, 0, RngPurpose::Initial);
  const Gait a = random_gait(rng, 16), b = random_gait(rng, 16);
  const Gait c = crossover(rng, a, b);
  int from_a = 0;
  for (size_t i = 0; i < c.size(); ++i) {
    const bool is_a = c[i].period == a[i].period && c[i].duty == a[i].duty && c[i].phase == a[i].phase;
    const bool is_b = c[i].period == b[i].period && c[i].duty == b[i].duty && c[i].phase == b[i].phase;
    EXPECT_TRUE(is_a || is_b);
    from_a += is_a;
  }
  EXPECT_GT(from_a, 0);
  EXPECT_LT(from_a, 16);
  const Material ma = random_material(rng), mb = random_material(rng);
  const Material mc = crossover(rng, ma, mb);
  EXPECT_TRUE(mc.friction == ma.friction || mc.friction == mb.friction);
  EXPECT_TRUE(mc.damping == ma.damping || mc.damping == mb.damping);
}

TEST(Genome, FileRoundTripsExactly) {
  const Genome g = sample_genome();
  const std::string text = format_genome(g, R"({"fitness": 1.5, "density": "low"})");
  const Genome back = parse_genome(text, "g.json", {"a", "b", "c"});
  ASSERT_EQ(back.gait.size(), 3u);
  EXPECT_EQ(back.muscles, g.muscles);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(back.gait[i].period, g.gait[i].period);
    EXPECT_EQ(back.gait[i].duty, g.gait[i].duty);
    EXPECT_EQ(back.gait[i].phase, g.gait[i].phase);
  }
  EXPECT_EQ(back.properties.shear_modulus, g.properties.shear_modulus);
  EXPECT_EQ(back.properties.friction, g.properties.friction);
  EXPECT_EQ(genome_key(back.gait, back.properties, "low"), genome_key(g.gait, g.properties, "low"));
  EXPECT_NE(genome_key(g.gait, g.properties, "low"), genome_key(g.gait, g.properties, "med"));
}

TEST(Genome, ErrorsNameTheFileAndTheElement) {
  const Genome g = sample_genome();
  const std::string text = format_genome(g);
  EXPECT_EQ(error_of([&] { parse_genome(text, "g.json", {"a", "b"}); }),
            "g.json: gait: has 3 muscle waves, expected 2 (one per muscle of the bundle)");
  EXPECT_EQ(error_of([&] { parse_genome(text, "g.json", {"a", "x", "c"}); }),
            "g.json: gait[1].muscle: is \"b\", expected \"x\" (the bundle's muscle 1)");
  Genome bad = g;
  bad.gait[2].duty = 0.99;
  EXPECT_EQ(error_of([&] { parse_genome(format_genome(bad), "g.json"); }).rfind("g.json: gait[2] (muscle \"c\").duty: 0.99 is out of bounds", 0), 0u)
      << error_of([&] { parse_genome(format_genome(bad), "g.json"); });
  bad = g;
  bad.properties.poisson_ratio = 0.48;
  EXPECT_NE(error_of([&] { parse_genome(format_genome(bad), "g.json"); }).find("g.json: properties.poisson_ratio: 0.48 is out of bounds"),
            std::string::npos);
  bad = g;
  bad.gait[0].phase = bad.gait[0].period;
  EXPECT_NE(error_of([&] { parse_genome(format_genome(bad), "g.json"); }).find("gait[0] (muscle \"a\").phase"),
            std::string::npos);
  EXPECT_EQ(error_of([&] { parse_genome(format_genome(g, R"({"colour": 1})"), "g.json"); }), "g.json: colour: unknown key");
  EXPECT_NE(error_of([&] { parse_genome("{\"format\": \"softgait-genome\", \"version\": 1, \"gait\": 3}", "g.json"); })
                .find("g.json: gait: expected an array"),
            std::string::npos);
}

// docs/evolution.md's property table is kMaterialProperties: names, units, bounds, defaults and
// descriptions, row for row.
TEST(Genome, TheDocumentedPropertyTableIsTheCodes) {
  std::istringstream doc(read_file(SOFTGAIT_SOURCE_DIR "/docs/evolution.md"));
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(doc, line);) {
    std::vector<std::string> cells;
    std::istringstream in(line);
    for (std::string cell; std::getline(in, cell, '|');) {
      const size_t a = cell.find_first_not_of(' '), b = cell.find_last_not_of(' ');
      cells.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
    }
    if (cells.size() == 6 && cells[0].empty())
      for (const MaterialProperty& p : kMaterialProperties)
        if (cells[1] == p.name) rows.push_back(cells);
  }
  ASSERT_EQ(rows.size(), std::size(kMaterialProperties));
  const Material defaults;
  for (size_t k = 0; k < rows.size(); ++k) {
    const MaterialProperty& p = kMaterialProperties[k];
    const std::vector<std::string>& r = rows[k];
    SCOPED_TRACE(p.name);
    EXPECT_EQ(r[1], p.name) << "the table's order is the genome's";
    EXPECT_EQ(r[2], p.unit);
    const size_t dots = r[3].find(" .. ");
    ASSERT_NE(dots, std::string::npos) << r[3];
    EXPECT_EQ(std::strtod(r[3].substr(0, dots).c_str(), nullptr), p.bounds.lo);
    EXPECT_EQ(std::strtod(r[3].substr(dots + 4).c_str(), nullptr), p.bounds.hi);
    EXPECT_EQ(std::strtod(r[4].c_str(), nullptr), defaults.*p.member);
    EXPECT_EQ(r[5], p.description);
  }
}
