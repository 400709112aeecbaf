// Transfer between densities (evolver/study/transfer.cpp): seed lists; Spearman, median ratio and the
// divergence counts on a constructed case; on the voxel bundle: the same report and CSV on 1 and 2
// threads, a zero nudge reproducing the reference, seeds drawing eval's genomes; bad inputs give
// one-line errors, from the library and the CLI.
#include "softgait/evolve/transfer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <regex>
#include <string>
#include <vector>

#include "run_test_util.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/evolve/run.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

namespace {

Evaluation ok(double distance) {
  Evaluation e;
  e.distance = e.fitness = distance;
  e.substeps = 2;
  return e;
}

Evaluation diverged(const std::string& reason) {
  Evaluation e;
  e.fitness = kDivergedFitness;
  e.distance = 0.3;  // a diverged run's distance must not enter the ratios
  e.diverged = true;
  e.reason = reason;
  return e;
}

const char* kCollapse = "step 52: centre of mass at height 0.05 m, below 0.5 x rest 0.12, falling at up to 0.4 g";
const char* kFastFall =
    "step 9: centre of mass at height 0.05 m, below 0.5 x rest 0.12, falling at up to 7.5 g (faster than 2 g: numerical)";
const char* kBlowUp = "step 130: node speed 512 m/s above 100";

TransferOptions small(const std::string& bundle, int threads) {
  TransferOptions o;
  o.bundle = bundle;
  o.seeds = {1, 2, 3, 4};
  o.densities = {"low", "medlow"};
  o.steps = 150;
  o.threads = threads;
  return o;
}

}  // namespace

TEST(Transfer, SeedListsKeepTheirOrder) {
  std::vector<std::uint64_t> all;
  for (std::uint64_t s = 1; s <= 24; ++s) all.push_back(s);
  EXPECT_EQ(parse_seed_list("1-24"), all);
  EXPECT_EQ(parse_seed_list("1,3,7-9"), (std::vector<std::uint64_t>{1, 3, 7, 8, 9}));
  EXPECT_EQ(parse_seed_list(" 9 , 2-3 "), (std::vector<std::uint64_t>{9, 2, 3}));
  EXPECT_EQ(parse_seed_list("0"), (std::vector<std::uint64_t>{0}));
  EXPECT_EQ(parse_seed_list("5-5"), (std::vector<std::uint64_t>{5}));
  EXPECT_TRUE(parse_seed_list("none").empty());
}

TEST(Transfer, BadSeedListsAreOneLineErrors) {
  for (const char* bad : {"", "1-", "-3", "a", "1,,2", "1,", "3-1", "1,1", "2-4,3", "1-2-3", "1.5", "9007199254740993",
                          "0-200000"}) {
    const std::string e = error_of([&] { parse_seed_list(bad); });
    EXPECT_EQ(e.rfind("--seeds", 0), 0u) << "\"" << bad << "\": " << e;
    EXPECT_EQ(e.find('\n'), std::string::npos);
  }
  EXPECT_NE(error_of([] { parse_seed_list("3-1"); }).find("reversed"), std::string::npos);
  EXPECT_NE(error_of([] { parse_seed_list("2-4,3"); }).find("seed 3 is listed twice"), std::string::npos);
}

TEST(Transfer, DivergenceReasonsSplitIntoCollapseAndNumerical) {
  EXPECT_EQ(diverged_kind(kCollapse), DivergedKind::Collapse);
  EXPECT_EQ(diverged_kind(kFastFall), DivergedKind::Numerical);
  EXPECT_EQ(diverged_kind(kBlowUp), DivergedKind::Numerical);
  EXPECT_EQ(diverged_kind("step 3: non-finite position or velocity at node 7"), DivergedKind::Numerical);
}

// Reference distances 1 2 3 4; the density's 0.5, diverged, 1.5, 2: ranks 2 1 3 4 against 1 2 3 4,
// sum d^2 = 2, rho = 1 - 6 * 2 / (4 * 15) = 0.8; ratios over the three ok on both 0.5 0.75 0.5:
// median 0.5.
TEST(Transfer, KnownSpearmanAndMedianRatio) {
  const std::vector<Evaluation> ref{ok(1), ok(2), ok(3), ok(4)};
  const TransferRow row = compare_to_reference({ok(0.5), diverged(kCollapse), ok(1.5), ok(2)}, ref, false);
  EXPECT_NEAR(row.spearman, 0.8, 1e-12);
  EXPECT_DOUBLE_EQ(row.median, 0.5);
  EXPECT_EQ(row.genomes, 4);
  EXPECT_EQ(row.compared, 3);
  EXPECT_EQ(row.diverged, 1);
  EXPECT_EQ(row.collapsed, 1);
  EXPECT_EQ(row.numerical, 0);
  EXPECT_FALSE(row.chaos);

  // Against itself: rho 1, every ratio 1.
  const TransferRow self = compare_to_reference(ref, ref, false);
  EXPECT_DOUBLE_EQ(self.spearman, 1.0);
  EXPECT_DOUBLE_EQ(self.median, 1.0);
  EXPECT_EQ(self.compared, 4);

  // An even count takes the mean of the middle two: ratios 2 2 3 5 -> 2.5. A diverged reference
  // run leaves its genome out of the ratios and counts on the reference's row, not this one's.
  const TransferRow even = compare_to_reference({ok(2), ok(4), ok(9), ok(20), ok(7)},
                                                {ok(1), ok(2), ok(3), ok(4), diverged(kBlowUp)}, false);
  EXPECT_DOUBLE_EQ(even.median, 2.5);
  EXPECT_EQ(even.compared, 4);
  EXPECT_EQ(even.diverged, 0);
  // Ranks 1 2 4 5 3 against 2 3 4 5 1 (the diverged reference lowest): sum d^2 = 1+1+0+0+4 = 6,
  // rho = 1 - 36 / 120 = 0.7.
  EXPECT_NEAR(even.spearman, 0.7, 1e-12);

  // Nothing ok on both: no median.
  const TransferRow none = compare_to_reference({diverged(kBlowUp), diverged(kFastFall)}, {ok(1), ok(2)}, false);
  EXPECT_TRUE(std::isnan(none.median));
  EXPECT_EQ(none.compared, 0);
  EXPECT_EQ(none.numerical, 2);
  EXPECT_EQ(none.spearman, 0.0);  // one side constant

  EXPECT_NE(error_of([&] { compare_to_reference({ok(1)}, ref, false); }).find("1 runs against 4"), std::string::npos);
}

// Nudged 1 2.2 2.7 diverged against 1 2 3 4: |relative change| 0 0.1 0.1 -> median 0.1; ranks
// 2 3 4 1 against 1 2 3 4, sum d^2 = 12, rho = 1 - 72 / 60 = -0.2.
TEST(Transfer, KnownChaosRow) {
  const TransferRow row =
      compare_to_reference({ok(1), ok(2.2), ok(2.7), diverged(kBlowUp)}, {ok(1), ok(2), ok(3), ok(4)}, true);
  EXPECT_TRUE(row.chaos);
  EXPECT_NEAR(row.median, 0.1, 1e-12);
  EXPECT_NEAR(row.spearman, -0.2, 1e-12);
  EXPECT_EQ(row.compared, 3);
  EXPECT_EQ(row.numerical, 1);
}

TEST(Transfer, SameReportAndCsvOnOneAndTwoThreads) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  TransferOptions one = small(bundle, 1), two = small(bundle, 2);
  one.out = t / "one.csv";
  two.out = t / "two.csv";
  std::vector<std::string> lines;
  two.progress = [&](const std::string& line) { lines.push_back(line); };
  const TransferReport a = run_transfer(one), b = run_transfer(two);

  EXPECT_EQ(text(one.out), text(two.out));
  EXPECT_EQ(text(one.out), format_transfer_csv(a));
  EXPECT_EQ(count_lines(text(one.out)), 1 + 3 * 4);  // header, 2 densities + the chaos runs, 4 genomes
  EXPECT_EQ(a.reference, "medlow");                   // the last listed
  ASSERT_EQ(a.rows.size(), 2u);
  ASSERT_EQ(b.rows.size(), 2u);
  for (size_t i = 0; i < a.rows.size(); ++i) {
    EXPECT_EQ(a.rows[i].density, b.rows[i].density);
    EXPECT_EQ(a.rows[i].spearman, b.rows[i].spearman);
    EXPECT_TRUE(a.rows[i].median == b.rows[i].median || (std::isnan(a.rows[i].median) && std::isnan(b.rows[i].median)));
    EXPECT_EQ(a.rows[i].diverged, b.rows[i].diverged);
  }
  EXPECT_EQ(a.rows[0].density, "low");
  EXPECT_EQ(a.rows[0].vertices, 56);
  EXPECT_EQ(a.rows[1].vertices, 261);
  EXPECT_EQ(a.chaos.spearman, b.chaos.spearman);
  EXPECT_EQ(a.genomes, (std::vector<std::string>{"seed:1", "seed:2", "seed:3", "seed:4"}));
  EXPECT_EQ(lines.size(), 3u);  // one per density and the chaos runs
  // The reference row against itself.
  const TransferRow& ref = a.rows[1];
  if (ref.compared > 0) {
    EXPECT_DOUBLE_EQ(ref.median, 1.0);
  }

  // The markdown table has a row per density and the chaos row; JSON the same numbers.
  const std::string md = format_transfer_report(a, false);
  EXPECT_NE(md.find("| low | 56 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| medlow, start +1e-06 m x | 261 |"), std::string::npos) << md;
  const json::Json j = json::parse(format_transfer_report(a, true), "transfer.json");
  ASSERT_EQ(j.at("densities").size(), 2u);
  EXPECT_EQ(j.at("densities")[0].at("spearman").get<double>(), a.rows[0].spearman);
  EXPECT_EQ(j.at("chaos").at("nudge").get<double>(), 1e-6);
  EXPECT_EQ(j.at("reference").get<std::string>(), "medlow");
}

// A transfer writing a CSV checkpoints its evaluations; one stopped part-way (here: its checkpoint
// cut to its first two evaluations and a torn line) continues from them and gives the CSV of an
// uninterrupted one. What the checkpoint holds is used, not evaluated again (a kept entry's
// distance edited to a marker, and one that is not a number, reach the CSV). It is kept after the
// CSV is written, and a run with another genome evaluates only that one. A checkpoint of other
// settings is refused in one line.
TEST(Transfer, AnInterruptedTransferContinuesFromItsCheckpoint) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  TransferOptions whole = small(bundle, 2), part = small(bundle, 2);
  whole.out = t / "whole.csv";
  part.out = t / "part.csv";
  std::string cut;  // the checkpoint after its first chunk
  part.progress = [&](const std::string&) {
    if (cut.empty()) cut = text(part.out + ".checkpoint");
  };
  run_transfer(whole);
  EXPECT_EQ(count_lines(text(whole.out + ".checkpoint")), 1 + 3 * 4);  // low, medlow, medlow nudged
  run_transfer(part);  // the same; `cut` holds the checkpoint after the first density
  ASSERT_EQ(count_lines(cut), 1 + 4);
  size_t at = 0;
  for (int line = 0; line < 3; ++line) at = cut.find('\n', at) + 1;
  std::ofstream(part.out + ".checkpoint") << cut.substr(0, at) << cut.substr(at, 20);  // key, 2 runs, a torn third
  std::filesystem::remove(part.out);
  part.progress = nullptr;
  run_transfer(part);
  EXPECT_EQ(text(part.out), text(whole.out));

  // Checkpoints of the first version wrote the numbers as JSON numbers.
  const std::string numeric = std::regex_replace(cut.substr(0, at), std::regex("\"(fitness|distance)\":\"([^\"]*)\""), "\"$1\":$2");
  ASSERT_NE(numeric, cut.substr(0, at));
  std::ofstream(part.out + ".checkpoint") << numeric;
  run_transfer(part);
  EXPECT_EQ(text(part.out), text(whole.out));

  for (const std::string marker : {"123.5", "nan"}) {
    std::string edited = cut.substr(0, at);
    const size_t d = edited.find("\"distance\":\"");
    ASSERT_NE(d, std::string::npos) << edited;
    const size_t v = d + 12, q = edited.find('"', v);
    edited.replace(v, q - v, marker);
    std::ofstream(part.out + ".checkpoint") << edited;
    run_transfer(part);
    EXPECT_NE(text(part.out).find(",0," + marker + ","), std::string::npos) << marker << "\n" << text(part.out);
  }

  // One genome more: only its three evaluations are added, and the CSV is a fresh run's.
  TransferOptions more = whole, fresh = whole;
  more.seeds.push_back(5);
  fresh.seeds.push_back(5);
  fresh.out = t / "fresh.csv";
  run_transfer(more);
  run_transfer(fresh);
  EXPECT_EQ(count_lines(text(whole.out + ".checkpoint")), 1 + 3 * 5);
  EXPECT_EQ(text(whole.out), text(fresh.out));

  std::ofstream(part.out + ".checkpoint") << cut;
  part.steps = 151;
  const std::string e = error_of([&] { run_transfer(part); });
  EXPECT_EQ(e, part.out + ".checkpoint: line 1: made with other settings (bundle, config, steps or nudge) or by another "
               "version, expected the same as this command's; delete the file to start over");
}

TEST(Transfer, ZeroNudgeReproducesTheReference) {
  TempDir t;
  TransferOptions o = small(write_voxel_bundle(t), 2);
  o.nudge = 0;
  o.densities = {"low"};
  const TransferReport r = run_transfer(o);
  ASSERT_EQ(r.evaluations.size(), 8u);
  for (size_t g = 0; g < 4; ++g) {
    const TransferEvaluation& a = r.evaluations[g];
    const TransferEvaluation& b = r.evaluations[4 + g];
    EXPECT_FALSE(a.nudged);
    EXPECT_TRUE(b.nudged);
    EXPECT_EQ(a.genome, b.genome);
    EXPECT_EQ(a.result.distance, b.result.distance);
    EXPECT_EQ(a.result.reason, b.result.reason);
  }
  ASSERT_GE(r.chaos.compared, 2) << "too few finished runs to rank";
  EXPECT_DOUBLE_EQ(r.chaos.spearman, 1.0);
  EXPECT_EQ(r.chaos.median, 0.0);
  EXPECT_EQ(r.chaos.diverged, r.rows[0].diverged);
}

// A seed draws the genome `eval --seed` draws; a genome file of it evaluates alike.
TEST(Transfer, SeedsAreEvalGenomesAndFilesJoinThem) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  EvalOptions e;
  e.bundle = bundle;
  e.seed = 3;
  e.density = "low";
  e.steps = 150;
  const EvalReport eval = evaluate_genome(e);
  const std::string file = write_text(t / "three.json", format_genome(eval.genome));

  TransferOptions o = small(bundle, 2);
  o.seeds = {3};
  o.genomes = {file};
  o.densities = {"low"};
  const TransferReport r = run_transfer(o);
  ASSERT_EQ(r.genomes, (std::vector<std::string>{"seed:3", file}));
  ASSERT_EQ(r.evaluations.size(), 4u);
  EXPECT_EQ(r.evaluations[0].result.distance, eval.distance);
  EXPECT_EQ(r.evaluations[1].result.distance, eval.distance);
  EXPECT_EQ(r.evaluations[0].result.diverged, eval.status == "diverged");
  if (eval.status == "ok") {
    EXPECT_EQ(r.evaluations[0].steps_done, 150);
  }
  EXPECT_DOUBLE_EQ(r.evaluations[0].sim_seconds, double(r.evaluations[0].steps_done) / 60.0);
}

TEST(Transfer, BadInputsAreOneLineErrors) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  auto fails = [&](const std::function<void(TransferOptions&)>& change) {
    TransferOptions o = small(bundle, 1);
    o.steps = 5;
    change(o);
    const std::string e = error_of([&] { run_transfer(o); });
    EXPECT_EQ(e.find('\n'), std::string::npos);
    return e;
  };
  EXPECT_EQ(fails([](TransferOptions& o) { o.densities = {"low", "high"}; }),
            bundle + ": no density \"high\", expected one of: low, medlow");
  EXPECT_EQ(fails([](TransferOptions& o) { o.reference = "high"; }),
            "--reference \"high\": not among the densities measured (low, medlow), expected one of them");
  EXPECT_EQ(fails([](TransferOptions& o) { o.densities = {"low"}; o.reference = "medlow"; }),
            "--reference \"medlow\": not among the densities measured (low), expected one of them");
  EXPECT_NE(fails([](TransferOptions& o) { o.densities = {"low", "low"}; }).find("listed twice"), std::string::npos);
  EXPECT_NE(fails([&](TransferOptions& o) { o.genomes = {t / "missing.json"}; }).find(t / "missing.json"),
            std::string::npos);
  EXPECT_EQ(fails([](TransferOptions& o) { o.seeds.clear(); }), "transfer: no genomes, expected --seeds or --genome");
  EXPECT_NE(fails([](TransferOptions& o) { o.nudge = std::nan(""); }).find("--nudge"), std::string::npos);
  EXPECT_NE(fails([](TransferOptions& o) { o.steps = 0; }).find("steps: expected an integer in [1, 100000000], found 0"),
            std::string::npos);
  EXPECT_NE(fails([&](TransferOptions& o) { o.bundle = t / "nowhere"; }).find(t / "nowhere"), std::string::npos);
  EXPECT_EQ(fails([&](TransferOptions& o) { o.out = t / "no/such/t.csv"; }),
            "-o " + t / "no/such/t.csv" + ": folder " + t / "no/such" + " does not exist, expected an existing folder");
}

TEST(Transfer, CliPrintsTheTableWritesTheCsvAndFailsInOneLine) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  const auto [rc, out] = run_cli({"transfer", bundle, "--seeds", "1-3", "--densities", "low,medlow", "--reference",
                                  "low", "--steps", "40", "--threads", "2", "-o", t / "t.csv"});
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("| medlow | 261 |"), std::string::npos) << out;
  EXPECT_NE(out.find("| low, start +1e-06 m x | 56 |"), std::string::npos) << out;
  EXPECT_EQ(count_lines(text(t / "t.csv")), 1 + 3 * 3);

  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"transfer", bundle, "--seeds", "4-2"},
        std::vector<std::string>{"transfer", bundle, "--densities", "low,max"},
        std::vector<std::string>{"transfer", bundle, "--reference", "max"},
        std::vector<std::string>{"transfer", bundle, "--genome", t / "missing.json"}}) {
    const auto [code, msg] = run_cli(bad);
    EXPECT_EQ(code, 1) << msg;
    EXPECT_EQ(msg.rfind("softgait-evolve: ", 0), 0u) << msg;
    EXPECT_EQ(count_lines(msg), 1) << msg;
  }
}
