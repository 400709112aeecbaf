// The bad-input corpus (tests/data/bad/cases.txt, format in its header) run through softgait-author
// and softgait-evolve as a user runs them: every case must exit non-zero with exactly one printable
// line on stderr that names the file and says what is wrong, and must create or change nothing.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "softgait/file_io.h"

namespace fs = std::filesystem;

namespace {

struct Case {
  int line = 0;
  std::string input, place, command, expected;
};
// How CTest's test list shows a case (instead of its bytes).
void PrintTo(const Case& c, std::ostream* os) { *os << "cases.txt:" << c.line << " " << c.input; }

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

std::vector<Case> read_cases() {
  std::vector<Case> cases;
  std::ifstream in(std::string(SOFTGAIT_BAD_DIR) + "/cases.txt");
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (trim(line).empty() || trim(line)[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream s(line);
    for (std::string part; std::getline(s, part, '|');) f.push_back(trim(part));
    if (f.size() != 4) throw std::runtime_error("cases.txt:" + std::to_string(n) + ": expected 4 fields");
    cases.push_back({n, f[0], f[1], f[2], f[3]});
  }
  return cases;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void spit(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (size_t i = 0; (i = s.find(from, i)) != std::string::npos; i += to.size()) s.replace(i, from.size(), to);
  return s;
}

// Every file and folder under `root` with its contents, to see that a failed command changed nothing.
std::map<std::string, std::string> snapshot(const fs::path& root) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(root))
    out[fs::relative(e.path(), root).string()] = e.is_directory() ? "<folder>" : slurp(e.path());
  return out;
}

std::string exe(const char* env, const char* fallback) {
  const char* v = std::getenv(env);
  return v && *v ? v : fallback;
}

// Point the bundle's manifest at its files' new contents, so a replaced file is read, not refused
// for its hash.
void rehash(const fs::path& bundle) {
  auto m = nlohmann::ordered_json::parse(slurp(bundle / "bundle.json"));
  for (auto& d : m["densities"]) {
    const auto& f = d["files"];
    d["hash"] = softgait::content_hash(slurp(bundle / f["obj"].get<std::string>()) +
                                       slurp(bundle / f["tet"].get<std::string>()) +
                                       slurp(bundle / f["muscles"].get<std::string>()));
  }
  spit(bundle / "bundle.json", m.dump(2) + "\n");
}

class BadInput : public testing::TestWithParam<Case> {};

TEST_P(BadInput, FailsWithOneLineAndWritesNothing) {
  const Case& c = GetParam();
  if (c.expected.rfind("KNOWN BUG", 0) == 0) GTEST_SKIP() << "cases.txt:" << c.line << ": " << c.expected;
  // "[name] text": the message names `name` (the file at fault) rather than the place's file.
  std::string named, expected = c.expected;
  if (!expected.empty() && expected[0] == '[') {
    const auto close = expected.find(']');
    named = expected.substr(1, close - 1);
    expected = trim(expected.substr(close + 1));
  }
  const char* fixture = std::getenv("SOFTGAIT_QUADRUPED_BUNDLE");
  ASSERT_TRUE(fixture && fs::is_directory(fixture)) << "SOFTGAIT_QUADRUPED_BUNDLE (the quadruped_bundle fixture)";
  const std::string bad = SOFTGAIT_BAD_DIR;
  const std::string author = exe("SOFTGAIT_AUTHOR_EXE", SOFTGAIT_AUTHOR_EXE);
  const std::string evolve = exe("SOFTGAIT_EVOLVE_EXE", SOFTGAIT_EVOLVE_EXE);
  const fs::path work = fs::temp_directory_path() / ("softgait-bad-" + std::to_string(getpid()) + "-" +
                                                     std::to_string(c.line));
  fs::remove_all(work);
  fs::create_directories(work / "scratch");
  const fs::path bundle = work / "scratch/bundle", run = work / "scratch/run", old = work / "scratch/old";
  const fs::path out = work / "scratch/out";

  fs::copy(fixture, bundle, fs::copy_options::recursive);
  if (c.command.find("{old}") != std::string::npos) fs::copy(fixture, old, fs::copy_options::recursive);
  if (c.command.find("{run}") != std::string::npos) {
    const std::string cmd = evolve + " run " + bundle.string() + " --config " + SOFTGAIT_TINY_EXPERIMENT +
                            " -o " + run.string() + " --threads 1 > " + (work / "setup.log").string() + " 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd << "\n" << slurp(work / "setup.log");
  }

  // Place the input.
  fs::path in = bad + "/" + c.input;
  std::vector<fs::path> targets;
  std::string name = c.input;
  bool update_hash = false;
  if (c.place != "-") {
    const auto slash = c.place.find('/');
    const std::string where = slash == std::string::npos ? "" : c.place.substr(0, slash);
    name = c.place.substr(slash == std::string::npos ? 0 : slash + 1);
    if (where.empty()) {
      targets = {work / "scratch" / name};
    } else if (where == "bundle" || where == "bundle-raw") {
      targets = {bundle / name};
      update_hash = where == "bundle" && name != "bundle.json";
    } else if (where == "run") {
      targets = {run / name};
      if (name == "checkpoint.json") targets.push_back(run / "checkpoint.prev.json");
    } else {
      FAIL() << "cases.txt:" << c.line << ": unknown place " << c.place;
    }
    for (const fs::path& t : targets) {
      fs::remove_all(t);
      if (c.input == "@dir")
        fs::create_directories(t);
      else if (c.input != "@missing")
        fs::copy_file(in, t);
    }
    in = targets.front();
    if (update_hash) rehash(bundle);
  }

  std::string cmd = c.command;
  for (const auto& [key, value] : std::vector<std::pair<std::string, std::string>>{
           {"{author}", author}, {"{evolve}", evolve}, {"{in}", in.string()}, {"{bundle}", bundle.string()},
           {"{run}", run.string()}, {"{out}", out.string()}, {"{old}", old.string()}})
    cmd = replace_all(cmd, key, value);
  const auto before = snapshot(work / "scratch");
  const fs::path out_log = work / "stdout.txt", err_log = work / "stderr.txt";
  // A bad input that is wrongly accepted would start real work: stop it after a while.
  const int status = std::system(("timeout -k 10 300 " + cmd + " > " + out_log.string() + " 2> " + err_log.string()).c_str());
  const std::string err = slurp(err_log);
  SCOPED_TRACE("cases.txt:" + std::to_string(c.line) + ": " + cmd + "\nstderr: " + err);

  ASSERT_TRUE(WIFEXITED(status)) << "killed by a signal";
  ASSERT_NE(WEXITSTATUS(status), 124) << "still running after 300 s: the input was accepted";
  EXPECT_NE(WEXITSTATUS(status), 0);
  EXPECT_LT(WEXITSTATUS(status), 3) << "exit 3 is an internal error, not a message about the input";
  ASSERT_FALSE(err.empty());
  EXPECT_EQ(err.find('\n'), err.size() - 1) << "expected exactly one line on stderr";
  for (const char ch : err.substr(0, err.size() - 1))
    EXPECT_TRUE(static_cast<unsigned char>(ch) >= 0x20 && ch != 0x7f) << "control character on stderr";
  if (named.empty()) {
    bool names_a_target = targets.empty() && err.find(name) != std::string::npos;
    for (const fs::path& t : targets) names_a_target = names_a_target || err.find(t.filename().string()) != std::string::npos;
    EXPECT_TRUE(names_a_target) << "the message should name " << name;
  } else {
    EXPECT_NE(err.find(named), std::string::npos) << "the message should name " << named;
  }
  EXPECT_NE(err.find(expected), std::string::npos) << "expected '" << expected << "'";
  EXPECT_FALSE(fs::exists(out)) << "output was created";
  EXPECT_TRUE(before == snapshot(work / "scratch")) << "inputs or an existing output were changed";
  if (!testing::Test::HasFailure()) fs::remove_all(work);
}

std::string case_name(const testing::TestParamInfo<Case>& info) {
  std::string n = "line" + std::to_string(info.param.line) + "_" +
                  (info.param.input[0] == '@' ? info.param.input.substr(1) + "_" + info.param.place : info.param.input);
  for (char& ch : n)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return n;
}

INSTANTIATE_TEST_SUITE_P(Corpus, BadInput, testing::ValuesIn(read_cases()), case_name);

}  // namespace
