// Tests of evolver/viz/replay.cpp: the replay simulates exactly what simulate() does, and its
// frames, filmstrip and MP4 show a moving robot.
#include <gtest/gtest.h>

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#include <stb_image.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>

#include "sim_test_util.h"
#include "softgait/error.h"
#include "softgait/evolve/replay.h"
#include "softgait/evolve/voxel_robot.h"
#include "softgait/render/scene.h"

using namespace softgait;
using namespace softgait::evolve;
namespace fs = std::filesystem;

namespace {

struct Png {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;  // width x height x 3
};

Png read_png(const std::string& path) {
  Png p;
  int n = 0;
  unsigned char* data = stbi_load(path.c_str(), &p.width, &p.height, &n, 3);
  if (!data) throw Error(path + ": cannot read PNG");
  p.rgb.assign(data, data + static_cast<size_t>(p.width) * p.height * 3);
  stbi_image_free(data);
  return p;
}

// Fraction of pixels that are not the white background.
double non_background_fraction(const Png& p) {
  long n = 0;
  for (size_t i = 0; i < p.rgb.size(); i += 3) n += !(p.rgb[i] == 255 && p.rgb[i + 1] == 255 && p.rgb[i + 2] == 255);
  return double(n) / (double(p.width) * p.height);
}

// Fraction of pixels whose colour differs between two same-size images.
double changed_fraction(const Png& a, const Png& b) {
  long n = 0;
  for (size_t i = 0; i < a.rgb.size(); i += 3) n += std::memcmp(&a.rgb[i], &b.rgb[i], 3) != 0;
  return double(n) / (double(a.width) * a.height);
}

// Pixels close to a palette colour (muscles while firing / relaxed).
long count_near(const Png& p, render::Colour c, int tol = 40) {
  const int r = int(c.r * 255), g = int(c.g * 255), b = int(c.b * 255);
  long n = 0;
  for (size_t i = 0; i < p.rgb.size(); i += 3)
    n += std::abs(p.rgb[i] - r) < tol && std::abs(p.rgb[i + 1] - g) < tol && std::abs(p.rgb[i + 2] - b) < tol;
  return n;
}

// stdout of argv run without a shell (for ffprobe).
std::string capture(const std::vector<std::string>& argv) {
  int fd[2];
  if (pipe(fd) != 0) return {};
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fd[1], 1);
    close(fd[0]);
    close(fd[1]);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execvp(args[0], args.data());
    _exit(127);
  }
  close(fd[1]);
  std::string out;
  char buf[4096];
  ssize_t n;
  while ((n = read(fd[0], buf, sizeof buf)) > 0) out.append(buf, static_cast<size_t>(n));
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << argv[0] << " failed";
  return out;
}

std::string probe_field(const std::string& out, const std::string& key) {
  const size_t at = out.find("\n" + key + "=");
  if (at == std::string::npos) return {};
  const size_t start = at + key.size() + 2;
  return out.substr(start, out.find('\n', start) - start);
}

std::string scratch_dir(const std::string& name) {
  const std::string dir = fs::temp_directory_path().string() + "/softgait-test-replay-" + std::to_string(getpid()) + "-" + name;
  fs::remove_all(dir);
  return dir;
}

// The voxel quadruped at divisions 1 walking its travelling wave for 2 s, replayed once for all tests.
struct Fixture {
  VoxelRobot robot = voxel_quadruped(1);
  SoftBodyModel model{robot.mesh, robot.muscles};
  std::vector<int> surface_to_tet;
  SurfaceMesh surface = boundary_surface(robot.mesh, &surface_to_tet);
  std::vector<MuscleWave> waves = quadruped_travelling_wave(0.5);
  SimSettings settings;
  ReplayOptions options;
  ReplayResult result;

  Fixture() {
    settings.steps = 120;
    options.out_dir = scratch_dir("walk");
    options.width = 320;
    options.height = 180;
    options.filmstrip_frames = 4;
    options.filmstrip_width = 200;
    options.title = "voxel quadruped, travelling wave";
    result = replay(model, robot.muscles, Material{}, waves, settings, surface, surface_to_tet, options);
  }
  ~Fixture() { fs::remove_all(options.out_dir); }
};

const Fixture& walk() {
  static std::unique_ptr<Fixture> f = std::make_unique<Fixture>();
  return *f;
}

}  // namespace

TEST(Replay, FrameStepsPlayInRealTime) {
  SimSettings s;
  s.steps = 10;
  EXPECT_EQ(replay_frame_steps(s, 30.0), (std::vector<long>{0, 2, 4, 6, 8, 10}));
  EXPECT_EQ(replay_frame_steps(s, 25.0), (std::vector<long>{0, 2, 5, 7, 10}));
  EXPECT_EQ(replay_frame_steps(s, 60.0).size(), 11u);
}

TEST(Replay, SimResultIsBitwiseSimulate) {
  const Fixture& f = walk();
  const SimResult plain = simulate(f.model, Material{}, f.waves, f.settings);
  ASSERT_EQ(plain.status, SimStatus::Ok) << plain.diverged_reason;
  EXPECT_EQ(test::result_hash(f.result.sim), test::result_hash(plain));
  ASSERT_EQ(f.result.sim.final_positions.size(), plain.final_positions.size());
  EXPECT_EQ(std::memcmp(f.result.sim.final_positions.data(), plain.final_positions.data(),
                        plain.final_positions.size() * sizeof(Vec3)), 0);
  EXPECT_GT(plain.path_length, 0.0);  // the robot moved, so the comparison means something
}

// A stiff body with damping below half the substep is unstable (material.h): the simulation retries
// with more substeps (max_substeps), and the replay shows that run, bitwise, not the attempt that
// blew up. This one blows up at the default 2 substeps and holds at more (both asserted below).
TEST(Replay, ShowsTheRunARetryEndedWith) {
  const Fixture& f = walk();
  Material stiff;
  stiff.shear_modulus = 2.0e6;
  stiff.damping = 0.0015;  // below (1/120 s) / 2
  SimSettings s = f.settings;
  s.steps = 60;
  s.max_substeps = 0;
  ASSERT_EQ(simulate(f.model, stiff, f.waves, s).status, SimStatus::Diverged);  // else nothing is retried
  s.max_substeps = 32;
  const SimResult retried = simulate(f.model, stiff, f.waves, s);
  ASSERT_EQ(retried.status, SimStatus::Ok) << retried.diverged_reason;
  ASSERT_GT(retried.substeps, s.substeps);
  ReplayOptions o = f.options;
  o.out_dir = scratch_dir("retry");
  o.mp4 = false;
  const ReplayResult r = replay(f.model, f.robot.muscles, stiff, f.waves, s, f.surface, f.surface_to_tet, o);
  EXPECT_EQ(test::result_hash(r.sim), test::result_hash(retried));
  EXPECT_EQ(r.sim.substeps, retried.substeps);
  EXPECT_EQ(r.frame_steps.size(), 31u);  // every frame of the 1 s run, none of the failed attempt's
  fs::remove_all(o.out_dir);
}

TEST(Replay, FramesShowAMovingRobot) {
  const Fixture& f = walk();
  ASSERT_EQ(f.result.frame_steps.size(), 61u);  // 2 s at 30 fps, plus the start
  EXPECT_EQ(f.result.frame_steps.back(), 120);
  const Png first = read_png(f.result.frames_dir + "/frame_00000.png");
  const Png last = read_png(f.result.frames_dir + "/frame_00060.png");
  EXPECT_FALSE(fs::exists(f.result.frames_dir + "/frame_00061.png"));
  EXPECT_EQ(first.width, 320);
  EXPECT_EQ(first.height, 180);
  EXPECT_GT(non_background_fraction(first), 0.05);
  EXPECT_GT(non_background_fraction(last), 0.05);
  EXPECT_GT(changed_fraction(first, last), 0.01);
  // Some frame shows a firing (red) muscle and a relaxed (yellow) one, beyond the colour key.
  long red = 0, yellow = 0;
  for (int k : {10, 20, 30, 40}) {
    char name[64];
    std::snprintf(name, sizeof name, "/frame_%05d.png", k);
    const Png p = read_png(f.result.frames_dir + name);
    red = std::max(red, count_near(p, render::palette::kMuscleActive));
    yellow = std::max(yellow, count_near(p, render::palette::kMuscle));
  }
  EXPECT_GT(red, 150);
  EXPECT_GT(yellow, 150);
  // The camera frames every node of the run.
  for (const Vec3& p : f.result.sim.final_positions)
    for (int i = 0; i < 3; ++i) {
      EXPECT_LE(f.result.framing.lo[i], p[i]);
      EXPECT_GE(f.result.framing.hi[i], p[i]);
    }
}

TEST(Replay, FilmstripHasOnePanelPerRequestedFrame) {
  const Fixture& f = walk();
  ASSERT_FALSE(f.result.filmstrip_path.empty());
  const Png strip = read_png(f.result.filmstrip_path);
  // contact_sheet layout: 4 panels of 200 x 113 in one row, gap 12, one label line.
  int text_h = 0;
  render::text_size("t", 3, nullptr, &text_h);
  EXPECT_EQ(strip.width, 4 * 200 + 5 * 12);
  EXPECT_EQ(strip.height, 113 + text_h + 6 + 2 * 12);
  EXPECT_GT(non_background_fraction(strip), 0.05);
}

TEST(Replay, Mp4IsAValidVideoOfEveryFrame) {
  const Fixture& f = walk();
  ASSERT_FALSE(f.result.mp4_path.empty());
  ASSERT_TRUE(fs::exists(f.result.mp4_path));
  for (const auto& e : fs::directory_iterator(f.options.out_dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  const std::string out = "\n" + capture({"ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                                          "-show_streams", f.result.mp4_path});
  EXPECT_EQ(probe_field(out, "codec_name"), f.result.encoder == "libx264" ? "h264" : "mpeg4");
  EXPECT_EQ(probe_field(out, "pix_fmt"), "yuv420p");
  EXPECT_EQ(probe_field(out, "width"), "320");
  EXPECT_EQ(probe_field(out, "height"), "180");
  EXPECT_EQ(probe_field(out, "nb_read_frames"), "61");
  EXPECT_EQ(probe_field(out, "r_frame_rate"), "30/1");
}

TEST(Replay, OddSizesAreEncodedAndFramesCanBeDropped) {
  const Fixture& f = walk();
  SimSettings s = f.settings;
  s.steps = 20;
  ReplayOptions o;
  o.out_dir = scratch_dir("odd");
  o.width = 121;
  o.height = 67;
  o.frames = false;
  o.filmstrip_frames = 0;
  const ReplayResult r = replay(f.model, f.robot.muscles, Material{}, f.waves, s, f.surface, f.surface_to_tet, o);
  EXPECT_TRUE(r.frames_dir.empty());
  EXPECT_FALSE(fs::exists(o.out_dir + "/frames"));
  EXPECT_TRUE(r.filmstrip_path.empty());
  const std::string out = "\n" + capture({"ffprobe", "-v", "error", "-show_streams", r.mp4_path});
  EXPECT_EQ(probe_field(out, "width"), "122");  // padded to even sides for yuv420p
  EXPECT_EQ(probe_field(out, "height"), "68");
  fs::remove_all(o.out_dir);
}

TEST(Replay, ErrorsAreClear) {
  const Fixture& f = walk();
  SimSettings s = f.settings;
  s.steps = 4;
  ReplayOptions o;
  o.out_dir = scratch_dir("errors");
  o.width = 64;
  o.height = 64;
  auto run = [&](const ReplayOptions& opt, const std::vector<MuscleWave>& waves) {
    replay(f.model, f.robot.muscles, Material{}, waves, s, f.surface, f.surface_to_tet, opt);
  };
  ReplayOptions bad = o;
  bad.view = "diagonal";
  EXPECT_THROW(run(bad, f.waves), Error);
  bad = o;
  bad.fps = 120;  // more frames than simulation steps
  EXPECT_THROW(run(bad, f.waves), Error);
  EXPECT_THROW(run(o, std::vector<MuscleWave>(3)), Error);

  // ffmpeg missing: PATH without it. The error says what to do, and nothing is written.
  const std::string saved = std::getenv("PATH") ? std::getenv("PATH") : "";
  const std::string empty_dir = scratch_dir("nopath");
  fs::create_directories(empty_dir);
  setenv("PATH", empty_dir.c_str(), 1);
  fs::remove_all(o.out_dir);
  try {
    run(o, f.waves);
    ADD_FAILURE() << "expected an Error without ffmpeg";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("ffmpeg not found on PATH: install ffmpeg (Debian: ffmpeg), or pass --no-mp4"),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(o.out_dir));
  setenv("PATH", saved.c_str(), 1);

  // ffmpeg that fails: a stand-in that exits 1 after writing to stderr.
  const std::string fake = empty_dir + "/ffmpeg";
  {
    FILE* fp = std::fopen(fake.c_str(), "w");
    ASSERT_TRUE(fp);
    std::fputs("#!/bin/sh\ncase \"$*\" in *-encoders*) echo ' V..... libx264 fake'; exit 0;; esac\n"
               "echo 'simulated encoder failure' >&2\nexit 3\n",
               fp);
    std::fclose(fp);
    chmod(fake.c_str(), 0755);
  }
  setenv("PATH", (empty_dir + ":" + saved).c_str(), 1);
  try {
    run(o, f.waves);
    ADD_FAILURE() << "expected an Error from a failing ffmpeg";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("replay.mp4"), std::string::npos) << what;
    EXPECT_NE(what.find("exit 3"), std::string::npos) << what;
    EXPECT_NE(what.find("simulated encoder failure"), std::string::npos) << what;
  }
  setenv("PATH", saved.c_str(), 1);
  EXPECT_FALSE(fs::exists(o.out_dir + "/replay.mp4"));
  fs::remove_all(empty_dir);
  fs::remove_all(o.out_dir);
}
