#include "softgait/evolve/replay.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <system_error>

#include "process.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/formats.h"
#include "softgait/render/renderer.h"

namespace softgait::evolve {

namespace {

namespace fs = std::filesystem;

render::View parse_view(const std::string& view) {
  if (view == "side") return render::View::Side;
  if (view == "top") return render::View::Top;
  if (view == "front") return render::View::Front;
  if (view == "iso") return render::View::Iso;
  throw Error("replay: unknown view \"" + view + "\", expected side, top, front or iso");
}

void check_inputs(const SoftBodyModel& model, const std::vector<Muscle>& muscles, const std::vector<MuscleWave>& waves,
                  const SimSettings& settings, const SurfaceMesh& surface, const std::vector<int>& surface_to_tet,
                  const ReplayOptions& o) {
  if (o.out_dir.empty()) throw Error("replay: out_dir is empty");
  if (!(o.fps > 0) || !std::isfinite(o.fps) || o.fps * settings.dt > 1.0 + 1e-9)
    throw Error("replay: fps must be in (0, 1 / dt] = (0, " + std::to_string(1.0 / settings.dt) + "], got " +
                std::to_string(o.fps));
  if (o.width < 16 || o.width > 4096 || o.height < 16 || o.height > 4096)
    throw Error("replay: frame size " + std::to_string(o.width) + " x " + std::to_string(o.height) +
                " outside [16, 4096]");
  if (o.supersample < 1 || o.supersample > 4) throw Error("replay: supersample must be in 1..4");
  if (o.filmstrip_frames < 0 || o.filmstrip_frames > 24) throw Error("replay: filmstrip_frames must be in 0..24");
  if (o.filmstrip_frames > 0 && (o.filmstrip_width < 16 || o.filmstrip_width > 2048))
    throw Error("replay: filmstrip_width must be in [16, 2048]");
  parse_view(o.view);
  if (muscles.size() != model.muscles().size())
    throw Error("replay: " + std::to_string(muscles.size()) + " muscles given, the model has " +
                std::to_string(model.muscles().size()));
  if (waves.size() != muscles.size())
    throw Error("replay: " + std::to_string(waves.size()) + " muscle waves for " + std::to_string(muscles.size()) +
                " muscles");
  const int nv = model.vertex_count();
  for (const Muscle& m : muscles)
    for (int v : m.vertices)
      if (v < 0 || v >= nv)
        throw Error("replay: muscle \"" + m.name + "\": vertex " + std::to_string(v) + " out of range (model has " +
                    std::to_string(nv) + " vertices)");
  if (surface_to_tet.size() != surface.vertices.size())
    throw Error("replay: surface_to_tet has " + std::to_string(surface_to_tet.size()) + " entries, the surface " +
                std::to_string(surface.vertices.size()) + " vertices");
  for (int v : surface_to_tet)
    if (v < 0 || v >= nv)
      throw Error("replay: surface_to_tet entry " + std::to_string(v) + " out of range (model has " +
                  std::to_string(nv) + " vertices)");
  const int ns = static_cast<int>(surface.vertices.size());
  for (const auto& f : surface.faces)
    for (int v : f)
      if (v < 0 || v >= ns) throw Error("replay: surface face index " + std::to_string(v) + " out of range");
}

void grow(Box3& box, bool& empty, Vec3 p) {
  if (empty) {
    box = {p, p};
    empty = false;
    return;
  }
  for (int i = 0; i < 3; ++i) {
    box.lo[i] = std::min(box.lo[i], p[i]);
    box.hi[i] = std::max(box.hi[i], p[i]);
  }
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same_bits(Vec3 a, Vec3 b) { return same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z); }

bool same_result(const SimResult& a, const SimResult& b) {
  if (a.status != b.status || a.diverged_reason != b.diverged_reason || a.steps_done != b.steps_done ||
      a.solves != b.solves || a.final_positions.size() != b.final_positions.size())
    return false;
  for (size_t i = 0; i < a.final_positions.size(); ++i)
    if (!same_bits(a.final_positions[i], b.final_positions[i])) return false;
  return same_bits(a.fitness, b.fitness) && same_bits(a.distance, b.distance) && same_bits(a.heading, b.heading) &&
         same_bits(a.path_length, b.path_length) && same_bits(a.com_start, b.com_start) &&
         same_bits(a.com_end, b.com_end) && same_bits(a.cap_fraction, b.cap_fraction) &&
         same_bits(a.mean_iterations, b.mean_iterations) && same_bits(a.contact_cap_fraction, b.contact_cap_fraction);
}

std::string seconds_label(double t) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "t = %.2f s", t);
  return buf;
}

std::string frame_name(size_t k) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "frame_%05zu.png", k);
  return buf;
}

// Removes frame_*.png left by an earlier, longer replay (ffmpeg would read them as more frames).
void remove_stale_frames(const std::string& dir) {
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() == 15 && name.compare(0, 6, "frame_") == 0 && name.compare(11, 4, ".png") == 0)
      fs::remove(it->path(), ec);
  }
}

// Fills a rectangle (clipped) with an opaque colour.
void fill_rect(render::Image& im, int x0, int y0, int w, int h, render::Colour c) {
  const uint8_t rgb[3] = {static_cast<uint8_t>(std::lround(c.r * 255)), static_cast<uint8_t>(std::lround(c.g * 255)),
                          static_cast<uint8_t>(std::lround(c.b * 255))};
  for (int y = std::max(0, y0); y < std::min(im.height, y0 + h); ++y)
    for (int x = std::max(0, x0); x < std::min(im.width, x0 + w); ++x) {
      uint8_t* p = im.pixel(x, y);
      p[0] = rgb[0], p[1] = rgb[1], p[2] = rgb[2], p[3] = 255;
    }
}

// A frame: a header band (time, title, muscle colour key) above the rendered scene, so text never
// covers the robot.
struct Header {
  int scale = 2;   // font scale of the title and key; the time is one step larger
  int height = 0;  // pixels
};

Header make_header(int frame_height) {
  Header h;
  h.scale = std::max(2, frame_height / 270);
  int th = 0;
  render::text_size("t", h.scale + 1, nullptr, &th);
  h.height = th + 6 * h.scale;
  return h;
}

render::Image compose_frame(const render::Image& scene, const Header& h, const std::string& time,
                            const std::string& title) {
  const render::Colour ink{0.1f, 0.1f, 0.12f, 1.0f}, grey{0.35f, 0.35f, 0.38f, 1.0f};
  render::Image im = render::make_image(scene.width, scene.height + h.height, render::palette::kBackground);
  for (int y = 0; y < scene.height; ++y)
    std::memcpy(im.pixel(0, h.height + y), scene.pixel(0, y), static_cast<size_t>(scene.width) * 4);
  fill_rect(im, 0, h.height - 1, im.width, 1, render::palette::kGrid);
  const int pad = 4 * h.scale;
  int time_w = 0, time_h = 0, small_h = 0;
  render::text_size(time, h.scale + 1, &time_w, &time_h);
  render::text_size("t", h.scale, nullptr, &small_h);
  const int top = (h.height - time_h) / 2, small_top = (h.height - small_h) / 2;
  render::draw_text(im, pad, top, time, ink, h.scale + 1);
  // The key, right-aligned: "[red] firing   [yellow] relaxed".
  const struct {
    const char* label;
    render::Colour colour;
  } keys[2] = {{"firing", render::palette::kMuscleActive}, {"relaxed", render::palette::kMuscle}};
  const int swatch_w = 8 * h.scale, swatch_h = 2 * h.scale, gap = 2 * h.scale;
  int x = im.width - pad;
  for (int k = 1; k >= 0; --k) {
    int w = 0;
    render::text_size(keys[k].label, h.scale, &w, nullptr);
    x -= w;
    render::draw_text(im, x, small_top, keys[k].label, grey, h.scale);
    x -= gap + swatch_w;
    fill_rect(im, x, (h.height - swatch_h) / 2, swatch_w, swatch_h, keys[k].colour);
    x -= 5 * gap;
  }
  // The title between the time and the key (cut off rather than overlapping the key).
  if (!title.empty()) {
    const int tx = pad + time_w + 6 * pad;
    std::string t = title;
    int w = 0;
    render::text_size(t, h.scale, &w, nullptr);
    while (!t.empty() && tx + w > x) {
      t.pop_back();
      render::text_size(t + "...", h.scale, &w, nullptr);
    }
    if (t.size() < title.size() && !t.empty()) t += "...";
    if (!t.empty()) render::draw_text(im, tx, small_top, t, grey, h.scale);
  }
  return im;
}

std::string format_fps(double fps) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", fps);
  return buf;
}

// Which H.264 encoder this ffmpeg has; falls back to MPEG-4 part 2 (always built in).
std::string pick_encoder() {
  detail::ProcessResult r;
  try {
    r = detail::run_process({"ffmpeg", "-hide_banner", "-loglevel", "error", "-encoders"});
  } catch (const Error& e) {
    throw Error(std::string("replay: ") + e.what() + ": install ffmpeg (Debian: ffmpeg), or pass --no-mp4 for frames and the filmstrip only");
  }
  if (!r.ok()) throw Error("ffmpeg -encoders failed (exit " + std::to_string(r.exit_code) + "): " + detail::last_line(r.err));
  return r.out.find(" libx264 ") != std::string::npos ? "libx264" : "mpeg4";
}

void encode_mp4(const std::string& frames_dir, size_t frame_count, double fps, const std::string& encoder,
                const std::string& mp4_path) {
  const std::string tmp = mp4_path + ".tmp-" + std::to_string(::getpid());
  std::vector<std::string> argv = {"ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "error", "-y",
                                   "-framerate", format_fps(fps), "-start_number", "0",
                                   "-i", frames_dir + "/frame_%05d.png", "-frames:v", std::to_string(frame_count),
                                   // yuv420p needs even sides.
                                   "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", encoder};
  if (encoder == "libx264") {
    for (const char* a : {"-preset", "medium", "-crf", "18"}) argv.push_back(a);
  } else {
    for (const char* a : {"-q:v", "3"}) argv.push_back(a);
  }
  for (const char* a : {"-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4"}) argv.push_back(a);
  argv.push_back(tmp);
  detail::ProcessResult r;
  try {
    r = detail::run_process(argv);
  } catch (const Error& e) {
    throw Error(mp4_path, 0, std::string("cannot encode the video: ") + e.what() + " (install ffmpeg)");
  }
  std::error_code ec;
  if (!r.ok()) {
    fs::remove(tmp, ec);
    const std::string how = r.signal ? "killed by signal " + std::to_string(r.signal) : "exit " + std::to_string(r.exit_code);
    throw Error(mp4_path, 0, "ffmpeg failed (" + how + "): " + detail::last_line(r.err));
  }
  fs::rename(tmp, mp4_path, ec);
  if (ec) {
    std::error_code ignore;
    fs::remove(tmp, ignore);
    throw Error(mp4_path, 0, "cannot rename the encoded video into place: " + ec.message());
  }
}

// The ParaView time series of a replay (ReplayOptions::vtk): a .vtu per shown frame in out/vtk/, the
// out/replay.pvd collection naming them with their times, and out/vtk/muscles.csv naming each
// muscle_index. Inactive (no folder) when `out_dir` is empty.
class VtkSeries {
 public:
  VtkSeries(const std::string& out_dir, const SoftBodyModel& model, const std::vector<Muscle>& muscles)
      : m_out(out_dir), m_model(model), m_muscles(muscles) {
    if (m_out.empty()) return;
    m_mesh.vertices = model.rest_positions();
    m_mesh.tets = model.tets();
    m_dir = m_out + "/vtk";
    detail::make_dirs(m_dir);
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(m_dir, ec))  // an earlier, longer replay's frames
      if (entry.path().extension() == ".vtu") fs::remove(entry.path(), ec);
    write_file_atomic(m_dir + "/muscles.csv", format_vtk_muscle_names(muscles));
  }

  // Frame k at time t: positions x, those of the step before (velocity over dt; 0 at the start),
  // and which muscles fire.
  void add(size_t k, double t, const std::vector<Vec3>& x, const std::vector<Vec3>& before, double dt,
           const std::vector<bool>& firing) {
    if (m_out.empty()) return;
    const size_t tets = m_mesh.tets.size(), cells = tets + m_muscles.size();
    const double nan = std::nan("");
    VtkData data;
    std::vector<Vec3> velocity(x.size());
    if (dt > 0)
      for (size_t i = 0; i < x.size(); ++i) velocity[i] = (x[i] - before[i]) * (1.0 / dt);
    std::vector<double> strain(cells, nan), volume_change(cells, nan), activation(cells, nan);
    for (size_t t_index = 0; t_index < tets; ++t_index) {
      const auto& tet = m_mesh.tets[t_index];
      const std::array<double, 9>& dm_inv = m_model.tet_rest_inverse()[t_index];
      const Vec3 x0 = x[static_cast<size_t>(tet[0])];
      double F[3][3];  // F = Ds Dm^-1, Ds's columns the deformed edges from vertex 0
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          F[i][j] = 0;
          for (int e = 0; e < 3; ++e) F[i][j] += (x[static_cast<size_t>(tet[e + 1])] - x0)[i] * dm_inv[3 * e + j];
        }
      double e2 = 0;  // |E|^2, E = (F^T F - I) / 2, the Green-Lagrange strain
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          double c = 0;
          for (int r = 0; r < 3; ++r) c += F[r][i] * F[r][j];
          const double e = 0.5 * (c - (i == j ? 1.0 : 0.0));
          e2 += e * e;
        }
      strain[t_index] = std::sqrt(e2);
      volume_change[t_index] = F[0][0] * (F[1][1] * F[2][2] - F[1][2] * F[2][1]) -
                               F[0][1] * (F[1][0] * F[2][2] - F[1][2] * F[2][0]) +
                               F[0][2] * (F[1][0] * F[2][1] - F[1][1] * F[2][0]) - 1.0;
    }
    for (size_t m = 0; m < m_muscles.size(); ++m) activation[tets + m] = firing[m] ? 1.0 : 0.0;
    data.point_vectors = {{"velocity", std::move(velocity)}};
    data.cell_scalars = {{"strain", std::move(strain)}, {"volume_change", std::move(volume_change)},
                         {"activation", std::move(activation)}};
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05zu.vtu", k);
    write_file_atomic(m_dir + "/" + name, format_vtu(x, m_mesh, m_muscles, data));
    m_frames.emplace_back(t, std::string("vtk/") + name);
  }

  // Writes replay.pvd and returns its path.
  std::string finish() {
    const std::string pvd = m_out + "/replay.pvd";
    write_file_atomic(pvd, format_pvd(m_frames));
    return pvd;
  }

 private:
  std::string m_out, m_dir;
  const SoftBodyModel& m_model;
  const std::vector<Muscle>& m_muscles;
  TetMesh m_mesh;
  std::vector<std::pair<double, std::string>> m_frames;
};

// replay()'s arguments, handed to its stages together.
struct Inputs {
  const SoftBodyModel& model;
  const std::vector<Muscle>& muscles;
  const Material& material;
  const std::vector<MuscleWave>& waves;
  const SimSettings& settings;
  const SurfaceMesh& rest_surface;
  const std::vector<int>& surface_to_tet;
  const ReplayOptions& options;
};

std::vector<Vec3> start_positions(const SoftBodyModel& model, const SimSettings& settings) {
  std::vector<Vec3> start = model.rest_positions();
  for (Vec3& p : start) p += settings.start_offset;
  return start;
}

// What the first, silent pass found: where the body goes and how the run went.
struct FirstPass {
  Box3 framing{};  // every node of every shown frame
  SimResult sim;
};

FirstPass frame_the_run(const Inputs& in, const std::vector<Vec3>& start, const std::vector<long>& wanted) {
  FirstPass first;
  bool empty = true;
  for (const Vec3& p : start) grow(first.framing, empty, p);
  size_t next = 1;
  first.sim = simulate(in.model, in.material, in.waves, in.settings, [&](long step, const std::vector<Vec3>& x) {
    if (step == 1) {  // the start, or a retry with more substeps starting over
      first.framing = Box3{};
      empty = true;
      for (const Vec3& p : start) grow(first.framing, empty, p);
      next = 1;
    }
    if (next < wanted.size() && step == wanted[next]) {
      for (const Vec3& p : x) grow(first.framing, empty, p);
      ++next;
    }
  });
  return first;
}

// Where the frames go: out_dir/frames when they are kept, a scratch folder (owned by `scratch`)
// when only the encoder needs them, nowhere otherwise.
std::string frames_folder(const ReplayOptions& o, std::unique_ptr<detail::TempDir>& scratch) {
  if (o.frames) {
    const std::string dir = o.out_dir + "/frames";
    detail::make_dirs(dir);
    remove_stale_frames(dir);
    return dir;
  }
  if (o.mp4) {
    scratch = std::make_unique<detail::TempDir>("softgait-replay");
    return scratch->path();
  }
  return {};
}

render::Camera scene_camera(const ReplayOptions& o, const Box3& framing, const Header& header) {
  render::Camera camera;
  camera.view = parse_view(o.view);
  camera.framing = framing;
  camera.width = o.width;
  camera.height = o.height - header.height;
  camera.supersample = o.supersample;
  camera.margin = 0.05;
  return camera;
}

render::Camera filmstrip_camera(render::Camera camera, const ReplayOptions& o) {
  camera.width = o.filmstrip_width;
  camera.height = std::max(16, static_cast<int>(std::lround(double(o.filmstrip_width) * o.height / o.width)));
  return camera;
}

// Filmstrip panels: evenly spaced over the frames that will exist (all of them if the run completes).
std::vector<size_t> filmstrip_indices(int panels, size_t frames) {
  std::vector<size_t> out;
  if (panels > 0) {
    const size_t n = std::min<size_t>(static_cast<size_t>(panels), frames);
    for (size_t i = 0; i < n; ++i) out.push_back(n == 1 ? 0 : (i * (frames - 1) + (n - 1) / 2) / (n - 1));
  }
  return out;
}

// The rendering pass: a second simulation that draws each shown frame as it reaches it, writes the
// frames and VTK files, and keeps the filmstrip's panels.
class RenderPass {
 public:
  RenderPass(const Inputs& in, const std::vector<long>& wanted, const Box3& framing, std::string frames_dir,
             const std::vector<Vec3>& start)
      : m_in(in),
        m_wanted(wanted),
        m_frames_dir(std::move(frames_dir)),
        m_keep_frames(in.options.frames || in.options.mp4),
        m_vtk(in.options.vtk ? in.options.out_dir : std::string(), in.model, in.muscles),
        m_header(make_header(in.options.height)),
        m_camera(scene_camera(in.options, framing, m_header)),
        m_strip_camera(filmstrip_camera(m_camera, in.options)),
        m_strip_frames(filmstrip_indices(in.options.filmstrip_frames, wanted.size())),
        m_trail{centre_of_mass(in.model, start)},
        m_surface(in.rest_surface),
        m_previous(start) {
    if (in.settings.ground) m_trail.back().y = kGroundY + 0.002;
  }

  // Renders the start, then simulates again and renders every shown frame; returns that run.
  SimResult run(const std::vector<Vec3>& start, int first_substeps) {
    render_frame(0, 0, start);
    size_t next = 1;
    // The rendering pass runs at the substeps the first pass ended with, so it never retries.
    SimSettings final_settings = m_in.settings;
    final_settings.substeps = first_substeps;
    final_settings.max_substeps = 0;
    return simulate(m_in.model, m_in.material, m_in.waves, final_settings, [&](long step, const std::vector<Vec3>& x) {
      if (m_in.settings.ground || step > 0) {
        Vec3 c = centre_of_mass(m_in.model, x);
        if (m_in.settings.ground) c.y = kGroundY + 0.002;  // the trail is drawn on the floor
        m_trail.push_back(c);
      }
      if (next < m_wanted.size() && step == m_wanted[next]) {
        render_frame(next, step, x);
        ++next;
      }
      if (m_in.options.vtk) m_previous = x;
    });
  }

  const std::vector<long>& frame_steps() const { return m_frame_steps; }

  // Writes filmstrip.png and returns its path, or nothing when there are no panels.
  std::string write_filmstrip() const {
    if (m_strip_panels.empty()) return {};
    const std::string path = m_in.options.out_dir + "/filmstrip.png";
    render::SheetStyle style;
    style.gap = 12;
    style.label_scale = 3;
    render::write_png(path, render::contact_sheet(m_strip_panels, m_strip_labels,
                                                  static_cast<int>(m_strip_panels.size()), style));
    return path;
  }

  std::string finish_vtk() { return m_vtk.finish(); }

 private:
  static constexpr double kGroundY = 0.0;  // simulate() puts the ground's top face at y = 0

  // The activation that drove the step just finished (its last substep), or t = 0 at the start.
  double activation_time(long step) const {
    const SimSettings& s = m_in.settings;
    return step == 0 ? 0.0 : (double(step) * s.substeps - 1.0) * s.dt / s.substeps;
  }

  render::Scene scene_at(const std::vector<Vec3>& x, double t_act) {
    for (size_t i = 0; i < m_surface.vertices.size(); ++i)
      m_surface.vertices[i] = x[static_cast<size_t>(m_in.surface_to_tet[i])];
    render::Scene scene;
    scene.add_mesh(m_surface, render::palette::kBody);
    if (m_in.settings.ground) scene.ground = render::Ground{};
    if (m_trail.size() > 1) {
      scene.add_polyline(m_trail, render::palette::kTrail, 3.0f);
      for (render::Line& l : scene.lines) l.hidden_opacity = 0.55f;  // the trail runs under the body
    }
    for (size_t m = 0; m < m_in.muscles.size(); ++m) {
      const auto& v = m_in.muscles[m].vertices;
      const Vec3 a = x[static_cast<size_t>(v[0])], b = x[static_cast<size_t>(v[1])];
      const bool firing = muscle_active(m_in.waves[m], t_act);
      scene.add_line(a, b, firing ? render::palette::kMuscleActive : render::palette::kMuscle, 5.0f);
      scene.add_marker(a, render::palette::kMarker, 7.0f);
      scene.add_marker(b, render::palette::kMarker, 7.0f);
    }
    return scene;
  }

  void render_frame(size_t k, long step, const std::vector<Vec3>& x) {
    const ReplayOptions& o = m_in.options;
    const double t_act = activation_time(step);
    const render::Scene scene = scene_at(x, t_act);
    const double t = double(step) * m_in.settings.dt;
    if (o.vtk) {
      std::vector<bool> firing(m_in.muscles.size());
      for (size_t m = 0; m < m_in.muscles.size(); ++m) firing[m] = muscle_active(m_in.waves[m], t_act);
      m_vtk.add(k, t, x, m_previous, step == 0 ? 0.0 : m_in.settings.dt, firing);
    }
    if (o.progress && (k + 1) % std::max<size_t>(1, m_wanted.size() / 10) == 0)
      o.progress("frame " + std::to_string(k + 1) + "/" + std::to_string(m_wanted.size()));
    if (m_keep_frames)
      render::write_png(m_frames_dir + "/" + frame_name(k),
                        compose_frame(m_renderer.render(scene, m_camera), m_header, seconds_label(t), o.title));
    if (std::find(m_strip_frames.begin(), m_strip_frames.end(), k) != m_strip_frames.end()) {
      m_strip_panels.push_back(m_renderer.render(scene, m_strip_camera));
      m_strip_labels.push_back(seconds_label(t));
    }
    m_frame_steps.push_back(step);
  }

  const Inputs& m_in;
  const std::vector<long>& m_wanted;
  const std::string m_frames_dir;
  const bool m_keep_frames;
  VtkSeries m_vtk;
  render::Renderer m_renderer;
  const Header m_header;
  const render::Camera m_camera, m_strip_camera;
  const std::vector<size_t> m_strip_frames;
  std::vector<render::Image> m_strip_panels;
  std::vector<std::string> m_strip_labels;
  std::vector<Vec3> m_trail;
  SurfaceMesh m_surface;
  std::vector<Vec3> m_previous;  // the positions a step before, for the velocities
  std::vector<long> m_frame_steps;
};

}  // namespace

std::vector<long> replay_frame_steps(const SimSettings& settings, double fps) {
  if (!(fps > 0) || !(settings.dt > 0)) throw Error("replay_frame_steps: fps and dt must be positive");
  std::vector<long> steps;
  const double steps_per_frame = 1.0 / (fps * settings.dt);
  for (long k = 0;; ++k) {
    const long s = std::lround(static_cast<double>(k) * steps_per_frame);
    if (s > settings.steps) break;
    if (steps.empty() || s != steps.back()) steps.push_back(s);
  }
  return steps;
}

ReplayResult replay(const SoftBodyModel& model, const std::vector<Muscle>& muscles, const Material& material,
                    const std::vector<MuscleWave>& waves, const SimSettings& settings,
                    const SurfaceMesh& rest_surface, const std::vector<int>& surface_to_tet,
                    const ReplayOptions& options) {
  check_inputs(model, muscles, waves, settings, rest_surface, surface_to_tet, options);
  const Inputs in{model, muscles, material, waves, settings, rest_surface, surface_to_tet, options};
  std::vector<long> wanted = replay_frame_steps(settings, options.fps);
  if (wanted.size() > 99999) throw Error("replay: more than 99999 frames; lower fps or steps");

  // Pass 1: where does the body go? Every node of every shown frame goes into the camera's box.
  const std::vector<Vec3> start = start_positions(model, settings);
  const FirstPass first = frame_the_run(in, start, wanted);
  // A diverged run stops early: show (and spread the filmstrip over) the steps it did.
  while (wanted.size() > 1 && wanted.back() > first.sim.steps_done) wanted.pop_back();

  // Pass 2: render.
  std::string encoder;
  if (options.mp4) encoder = pick_encoder();  // before anything is written: a missing ffmpeg fails fast
  ReplayResult result;
  result.framing = first.framing;
  detail::make_dirs(options.out_dir);
  std::unique_ptr<detail::TempDir> scratch;  // frames only the encoder needs
  const std::string frames_dir = frames_folder(options, scratch);
  if (options.frames) result.frames_dir = frames_dir;
  RenderPass pass(in, wanted, first.framing, frames_dir, start);
  result.sim = pass.run(start, first.sim.substeps);
  if (!same_result(first.sim, result.sim))
    throw Error("replay: the rendering pass's simulation differs from the first pass: simulate() is not "
                "deterministic for these inputs");
  result.frame_steps = pass.frame_steps();

  result.filmstrip_path = pass.write_filmstrip();
  if (options.vtk) result.pvd_path = pass.finish_vtk();
  if (options.mp4) {
    if (options.progress) options.progress("encoding " + std::to_string(result.frame_steps.size()) + " frames");
    result.encoder = encoder;
    result.mp4_path = options.out_dir + "/replay.mp4";
    encode_mp4(frames_dir, result.frame_steps.size(), options.fps, encoder, result.mp4_path);
  }
  return result;
}

}  // namespace softgait::evolve
