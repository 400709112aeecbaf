#pragma once
/// Replay of one genome: simulated again exactly as it was evaluated, rendered to PNG frames, an MP4
/// (through the ffmpeg program) and a filmstrip of a few frames side by side.
#include <optional>
#include <functional>
#include <string>
#include <vector>

#include "softgait/evolve/material.h"
#include "softgait/evolve/simulate.h"
#include "softgait/evolve/soft_body_model.h"
#include "softgait/geometry.h"
#include "softgait/muscle.h"

namespace softgait::evolve {

/// What to render and where. Defaults give a 30 fps 960 x 540 iso video of the whole run.
struct ReplayOptions {
  std::string out_dir;          ///< created if missing; receives frames/, replay.mp4, filmstrip.png
  double fps = 30.0;            ///< video frames per simulated second, in (0, 1 / dt]
  int width = 960, height = 540;  ///< frame size in pixels, each in [16, 4096]
  std::string view = "iso";     ///< "side", "top", "front" or "iso"
  int supersample = 2;          ///< anti-aliasing factor per axis, 1..4 (3 looks best, costs 2.2x)
  bool frames = true;           ///< keep frames/frame_00000.png ...; false: the encoder's copies go to a temp folder
  bool mp4 = true;              ///< encode replay.mp4 (H.264 yuv420p when ffmpeg has libx264, else MPEG-4)
  int filmstrip_frames = 6;     ///< panels of filmstrip.png, evenly spaced over the run; 0 for none
  int filmstrip_width = 480;    ///< pixel width of one filmstrip panel (height keeps the aspect)
  std::string title;            ///< optional line drawn under the time label (e.g. "best of gen 120")
  /// Also write a ParaView time series of the shown frames: replay.pvd and vtk/frame_00000.vtu ...
  /// (node velocity, per-tet strain and volume change, muscle lines with their activation) and
  /// vtk/muscles.csv naming each muscle_index.
  bool vtk = false;
  /// Receives a line now and then while frames are rendered (`frame 120/400`), and when encoding.
  std::function<void(const std::string&)> progress;
};

/// What replay() did.
struct ReplayResult {
  SimResult sim;                  ///< bitwise the SimResult simulate() gives for the same inputs
  Box3 framing;                   ///< region the fixed camera frames (every node of every frame)
  std::vector<long> frame_steps;  ///< #frames: simulation step shown by each frame (0 = start)
  std::string frames_dir;         ///< out_dir/frames, empty when frames were not kept
  std::string mp4_path;           ///< out_dir/replay.mp4, empty when mp4 is off
  std::string encoder;            ///< "libx264" or "mpeg4", empty when mp4 is off
  std::string filmstrip_path;     ///< out_dir/filmstrip.png, empty when filmstrip_frames is 0
  std::string pvd_path;           ///< out_dir/replay.pvd, empty without vtk
};

/// Simulate `model` (built from a tet mesh whose muscles are `muscles`, one MuscleWave each) with the
/// step callback and render the run. `rest_surface` is the mesh's boundary and `surface_to_tet` its
/// #Vs indices into the tet vertices (both from boundary_surface). The camera stays fixed: a first,
/// silent simulation finds the box every node visits; the second one renders (and must agree with
/// the first bit for bit). Throws Error for inconsistent inputs, unwritable files, and when ffmpeg
/// is missing or fails (the MP4 is encoded to a temporary name and renamed into place).
ReplayResult replay(const SoftBodyModel& model, const std::vector<Muscle>& muscles, const Material& material,
                    const std::vector<MuscleWave>& waves, const SimSettings& settings,
                    const SurfaceMesh& rest_surface, const std::vector<int>& surface_to_tet,
                    const ReplayOptions& options);

/// The simulation steps replay() shows for `settings` and `fps`: frame k shows step round(k / (fps dt)),
/// from step 0 (the rest shape) to settings.steps, so the video plays in real time.
std::vector<long> replay_frame_steps(const SimSettings& settings, double fps);

}  // namespace softgait::evolve

namespace softgait::evolve {

/// `softgait-evolve replay`: which genome, on which mesh, with which settings.
struct ReplayRequest {
  /// A run folder (its best.json, config.json and best density) or a genome file.
  std::string source;
  std::string bundle;   ///< bundle folder (empty with a run folder: the run's own bundle)
  std::string density;  ///< empty: the genome's "density", else the bundle's first
  std::string config;   ///< settings file (empty: the run's config.json, or the defaults)
  std::optional<long long> steps;  ///< overrides the settings' (apply_overrides)
  ReplayOptions options;  ///< out_dir empty with a run folder: RUN/replay
};

/// Resolve the request (genome checked against the density's muscles) and replay it.
ReplayResult replay_genome(const ReplayRequest& request);

}  // namespace softgait::evolve
