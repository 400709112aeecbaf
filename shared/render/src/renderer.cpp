// The OSMesa renderer: fixed-function GL into a supersampled off-screen buffer, box-filtered down.
//
// Lighting is computed on the CPU and sent as vertex colours, so the look does not depend on the
// GL implementation's lighting model and stays identical from frame to frame. Wide lines and
// markers are built as screen-space triangles (round caps, exact widths) from our own projection of
// their endpoints; they are drawn twice: once depth-tested, once faintly where they are hidden.
#include "softgait/render/renderer.h"

#define GL_GLEXT_PROTOTYPES  // buffer objects (GL 1.5), exported by libOSMesa
#include <GL/gl.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <string>
#include <utility>

#include "softgait/error.h"

namespace softgait::render {
namespace {

constexpr int kMaxOutputSide = 8192;
constexpr int kMaxInternalSide = 8192;
constexpr double kPi = 3.14159265358979323846;

struct Vertex {
  float x, y, z;
  uint8_t rgba[4];
};
static_assert(sizeof(Vertex) == 16, "Vertex is packed as GL expects (stride 16)");

using Rgba = std::array<uint8_t, 4>;

// Same rounding as image.cpp (in float), so a Colour maps to the same byte everywhere.
uint8_t to_byte(double v) {
  return static_cast<uint8_t>(std::lround(std::clamp(static_cast<float>(v), 0.0f, 1.0f) * 255.0f));
}
Rgba bytes(Colour c, double alpha_scale = 1.0) {
  return {to_byte(c.r), to_byte(c.g), to_byte(c.b), to_byte(c.a * alpha_scale)};
}
Vertex vertex(double x, double y, double z, const Rgba& c) {
  return {static_cast<float>(x), static_cast<float>(y), static_cast<float>(z), {c[0], c[1], c[2], c[3]}};
}
Vertex vertex(Vec3 p, const Rgba& c) { return vertex(p.x, p.y, p.z, c); }

Vec3 normalized(Vec3 v) {
  double n = norm(v);
  return n > 0 ? v / n : v;
}

/// Column-major 4 x 4 matrix, as glLoadMatrixd takes it.
struct Mat4 {
  std::array<double, 16> m{};
};
Mat4 multiply(const Mat4& a, const Mat4& b) {
  Mat4 out;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += a.m[k * 4 + r] * b.m[c * 4 + k];
      out.m[c * 4 + r] = s;
    }
  return out;
}
std::array<double, 4> apply(const Mat4& a, Vec3 p) {
  std::array<double, 4> out{};
  for (int r = 0; r < 4; ++r) out[r] = a.m[r] * p.x + a.m[4 + r] * p.y + a.m[8 + r] * p.z + a.m[12 + r];
  return out;
}

/// The camera after framing, in internal (supersampled) pixels.
struct Frame {
  Vec3 eye, right, up, forward;
  bool perspective = true;
  Mat4 view, projection, view_projection;
  int width = 0, height = 0, ss = 1;
  double bias = 0;  // world distance lines and markers are pulled toward the eye
  // Ground slab: top at y = height over [x0, x1] x [z0, z1].
  double gx0 = 0, gx1 = 0, gz0 = 0, gz1 = 0, thickness = 0, spacing = 0;
  double fog_start = 0, fog_end = 0;  // eye distances over which a perspective ground fades out

  /// Direction from p toward the eye (unit).
  Vec3 to_eye(Vec3 p) const { return perspective ? normalized(eye - p) : forward * -1.0; }
};

double nice_step(double raw) {
  if (!(raw > 0)) return 1.0;
  double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw * 0.999) return m * p;
  return 10.0 * p;
}

std::string str(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

void check_point(Vec3 p, const std::string& what) {
  if (!is_finite(p)) throw Error("render: " + what + " is not finite");
}

void validate(const Scene& scene, const Camera& camera) {
  if (camera.width < 1 || camera.height < 1 || camera.width > kMaxOutputSide ||
      camera.height > kMaxOutputSide)
    throw Error("render: image size " + std::to_string(camera.width) + " x " + std::to_string(camera.height) +
                " outside 1.." + std::to_string(kMaxOutputSide));
  if (camera.supersample < 1 || camera.supersample > 4)
    throw Error("render: supersample " + std::to_string(camera.supersample) + " outside 1..4");
  if (!(camera.margin >= 0 && camera.margin <= 0.45))
    throw Error("render: camera margin " + str(camera.margin) + " outside [0, 0.45]");
  if (camera.projection == Projection::Perspective && !(camera.fov_y_deg >= 1 && camera.fov_y_deg <= 150))
    throw Error("render: camera fov_y_deg " + str(camera.fov_y_deg) + " outside [1, 150]");
  if (!std::isfinite(camera.azimuth_deg) || !std::isfinite(camera.elevation_deg))
    throw Error("render: camera azimuth/elevation not finite");
  if (camera.framing) {
    const Box3& b = *camera.framing;
    if (!is_finite(b.lo) || !is_finite(b.hi) || b.lo.x > b.hi.x || b.lo.y > b.hi.y || b.lo.z > b.hi.z)
      throw Error("render: camera framing box is not finite or has lo > hi");
  }
  for (size_t i = 0; i < scene.meshes.size(); ++i) {
    const SurfaceMesh& mesh = scene.meshes[i].mesh;
    const std::string name = "mesh " + std::to_string(i);
    for (size_t v = 0; v < mesh.vertices.size(); ++v)
      check_point(mesh.vertices[v], name + ": vertex " + std::to_string(v));
    const long nv = static_cast<long>(mesh.vertices.size());
    for (size_t f = 0; f < mesh.faces.size(); ++f)
      for (int v : mesh.faces[f])
        if (v < 0 || v >= nv)
          throw Error("render: " + name + ": face " + std::to_string(f) + " uses vertex " +
                      std::to_string(v) + " (mesh has " + std::to_string(nv) + " vertices)");
    if (!(scene.meshes[i].edge_width_px >= 0 && scene.meshes[i].edge_width_px <= 64))
      throw Error("render: " + name + ": edge_width_px outside [0, 64]");
  }
  for (size_t i = 0; i < scene.lines.size(); ++i) {
    const Line& line = scene.lines[i];
    check_point(line.a, "line " + std::to_string(i) + " start");
    check_point(line.b, "line " + std::to_string(i) + " end");
    if (!(line.width_px >= 0 && line.width_px <= 256))
      throw Error("render: line " + std::to_string(i) + ": width_px outside [0, 256]");
  }
  for (size_t i = 0; i < scene.markers.size(); ++i) {
    const Marker& m = scene.markers[i];
    check_point(m.position, "marker " + std::to_string(i));
    if (!(m.size_px >= 0 && m.size_px <= 512) || !(m.outline_px >= 0 && m.outline_px <= 64))
      throw Error("render: marker " + std::to_string(i) + ": size_px or outline_px out of range");
  }
  if (scene.ground) {
    const Ground& g = *scene.ground;
    if (!std::isfinite(g.height) || !std::isfinite(g.grid_spacing) || g.grid_spacing < 0)
      throw Error("render: ground height/grid_spacing must be finite, spacing >= 0");
  }
}

void basis(const Camera& camera, Frame* frame) {
  double az = camera.azimuth_deg, el = camera.elevation_deg;
  switch (camera.view) {
    case View::Side:
      az = 0, el = 0;
      break;
    case View::Front:
      az = 90, el = 0;
      break;
    case View::Top:
      az = 0, el = 90;
      break;
    case View::Iso:
      az = 45, el = std::atan(1.0 / std::sqrt(2.0)) * 180.0 / kPi;
      break;
    case View::Orbit:
      break;
  }
  const double a = az * kPi / 180.0, e = el * kPi / 180.0;
  const Vec3 horizontal{std::sin(a), 0.0, std::cos(a)};
  const Vec3 to_eye{std::sin(a) * std::cos(e), std::sin(e), std::cos(a) * std::cos(e)};
  // Looking straight down (up), "up" on the image is away from (toward) the azimuth direction.
  Vec3 up_hint{0, 1, 0};
  if (std::abs(std::cos(e)) < 1e-6) up_hint = horizontal * (std::sin(e) > 0 ? -1.0 : 1.0);
  frame->forward = normalized(to_eye * -1.0);
  frame->right = normalized(cross(frame->forward, up_hint));
  frame->up = cross(frame->right, frame->forward);
}

std::array<Vec3, 8> corners(const Box3& b) {
  std::array<Vec3, 8> out;
  for (int i = 0; i < 8; ++i)
    out[i] = {(i & 1) ? b.hi.x : b.lo.x, (i & 2) ? b.hi.y : b.lo.y, (i & 4) ? b.hi.z : b.lo.z};
  return out;
}

// The box a camera frames: its framing box or the scene's content, the ground's height included,
// and a unit cube around a single point.
Box3 framed_box(const Scene& scene, const Camera& camera, const Box3& content) {
  Box3 box = camera.framing ? *camera.framing : content;
  if (scene.ground) {
    box.lo.y = std::min(box.lo.y, scene.ground->height);
    box.hi.y = std::max(box.hi.y, scene.ground->height);
  }
  if (box.diagonal() < 1e-9) {  // nothing to frame: a unit cube around the point
    box.lo -= Vec3{0.5, 0.5, 0.5};
    box.hi += Vec3{0.5, 0.5, 0.5};
  }
  return box;
}

// The image window in view coordinates (tangents for perspective): centre (mx, my), size w x h.
struct Window {
  double mx, my, w, h;
};

// Window tight around the projected box (off-axis for perspective), then margin and aspect.
Window frame_window(const Frame& fr, const std::array<Vec3, 8>& box_corners, double radius, double d, double fill,
                    double aspect) {
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (Vec3 p : box_corners) {
    const Vec3 q = p - fr.eye;
    double x = dot(q, fr.right), y = dot(q, fr.up);
    if (fr.perspective) {
      const double z = dot(q, fr.forward);
      x /= z, y /= z;
    }
    x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
  const double tiny = 1e-3 * (fr.perspective ? radius / d : radius);
  double w = std::max(x1 - x0, tiny) / std::max(fill, 0.05),
         h = std::max(y1 - y0, tiny) / std::max(fill, 0.05);
  if (w / h < aspect)
    w = h * aspect;
  else
    h = w / aspect;
  return {0.5 * (x0 + x1), 0.5 * (y0 + y1), w, h};
}

// Ground slab around the framed region, snapped to the grid: sets the frame's grid and adds the
// slab's corners to `depth_points`.
void frame_ground(const Ground& g, const Box3& box, Frame& fr, std::vector<Vec3>& depth_points) {
  const Vec3 s = box.size();
  const double extent = std::max({s.x, s.z, s.y});
  // A perspective ground reaches further and fades into the background before its edge.
  const double pad = (fr.perspective ? 1.5 : 0.6) * extent;
  double spacing = g.grid_spacing > 0 ? g.grid_spacing : nice_step((std::max(s.x, s.z) + 2 * pad) / 14.0);
  while ((std::max(s.x, s.z) + 2 * pad) / spacing > 400) spacing *= 2;  // keep the grid legible
  fr.spacing = spacing;
  fr.gx0 = std::floor((box.lo.x - pad) / spacing) * spacing;
  fr.gx1 = std::ceil((box.hi.x + pad) / spacing) * spacing;
  fr.gz0 = std::floor((box.lo.z - pad) / spacing) * spacing;
  fr.gz1 = std::ceil((box.hi.z + pad) / spacing) * spacing;
  fr.thickness = 0.25 * extent;
  const Box3 slab{{fr.gx0, g.height - fr.thickness, fr.gz0}, {fr.gx1, g.height, fr.gz1}};
  for (Vec3 p : corners(slab)) depth_points.push_back(p);
}

// The view matrix from the frame's eye and basis, and the projection of `window` between the
// depths dmin and dmax of everything drawn (d: the eye's distance from the box centre).
void frame_matrices(Frame& fr, const Window& window, double d, double radius, double dmin, double dmax) {
  Mat4& v = fr.view;
  const Vec3 r = fr.right, u = fr.up, f = fr.forward, e = fr.eye;
  // clang-format off
  v.m = {r.x, u.x, -f.x, 0,
         r.y, u.y, -f.y, 0,
         r.z, u.z, -f.z, 0,
         -dot(r, e), -dot(u, e), dot(f, e), 1};  // columns: rows are right, up, -forward
  // clang-format on

  Mat4& p = fr.projection;
  const double mx = window.mx, my = window.my, w = window.w, h = window.h;
  double l = mx - w / 2, rt = mx + w / 2, b = my - h / 2, t = my + h / 2;
  if (fr.perspective) {
    const double far = dmax * 1.02 + 1e-9;
    // The framed box never crosses the near plane; only the ground in front of it may be cut.
    const double box_near = d - radius;
    const double near = std::max({dmin * 0.98, 0.5 * box_near, far * 0.01});
    l *= near, rt *= near, b *= near, t *= near;
    // clang-format off
    p.m = {2 * near / (rt - l), 0, 0, 0,
           0, 2 * near / (t - b), 0, 0,
           (rt + l) / (rt - l), (t + b) / (t - b), -(far + near) / (far - near), -1,
           0, 0, -2 * far * near / (far - near), 0};  // columns, as glFrustum
    // clang-format on
  } else {
    const double pad = 0.02 * (dmax - dmin) + 1e-9;
    const double near = dmin - pad, far = dmax + pad;
    // clang-format off
    p.m = {2 / (rt - l), 0, 0, 0,
           0, 2 / (t - b), 0, 0,
           0, 0, -2 / (far - near), 0,
           -(rt + l) / (rt - l), -(t + b) / (t - b), -(far + near) / (far - near), 1};  // as glOrtho
    // clang-format on
  }
  fr.view_projection = multiply(fr.projection, fr.view);
}

Frame frame_camera(const Scene& scene, const Camera& camera) {
  Frame fr;
  fr.ss = std::max(1, std::min(camera.supersample, kMaxInternalSide / std::max(camera.width, camera.height)));
  fr.width = camera.width * fr.ss;
  fr.height = camera.height * fr.ss;
  fr.perspective = camera.projection == Projection::Perspective;
  basis(camera, &fr);

  const Box3 content = bounds(scene);
  const Box3 box = framed_box(scene, camera, content);
  const Vec3 c = box.centre();
  const double radius = 0.5 * box.diagonal();
  const double aspect = static_cast<double>(camera.width) / camera.height;
  const double fill = 1.0 - 2.0 * camera.margin;
  const auto box_corners = corners(box);

  // Eye distance: perspective needs every corner inside the field of view; ortho only needs the
  // eye outside the box.
  double d = 3.0 * radius;
  if (fr.perspective) {
    const double tan_y = std::tan(camera.fov_y_deg * kPi / 360.0);
    const double tan_x = tan_y * aspect;
    d = 1.05 * radius;
    for (Vec3 p : box_corners) {
      const Vec3 q = p - c;
      const double x = dot(q, fr.right), y = dot(q, fr.up), z = dot(q, fr.forward);
      d = std::max(d, std::max(std::abs(x) / (tan_x * fill), std::abs(y) / (tan_y * fill)) - z);
    }
  }
  fr.eye = c - fr.forward * d;
  fr.bias = 0.004 * radius;
  const Window window = frame_window(fr, box_corners, radius, d, fill, aspect);

  std::vector<Vec3> depth_points(box_corners.begin(), box_corners.end());
  for (Vec3 p : corners(content)) depth_points.push_back(p);
  if (scene.ground) frame_ground(*scene.ground, box, fr, depth_points);
  double box_far = 0;
  for (Vec3 p : box_corners) box_far = std::max(box_far, norm(p - fr.eye));
  fr.fog_start = box_far;
  fr.fog_end = box_far + 1.2 * box.size().x + 0.6 * box.size().z + 0.5 * radius;
  double dmin = 1e300, dmax = -1e300;
  for (Vec3 p : depth_points) {
    const double z = dot(p - fr.eye, fr.forward);
    dmin = std::min(dmin, z), dmax = std::max(dmax, z);
  }
  frame_matrices(fr, window, d, radius, dmin, dmax);
  return fr;
}

/// Lighting fixed to the camera (key from the upper left, a weak fill from the right, a sky/ground
/// ambient term), so that every view of a body reads the same way.
struct Lights {
  Vec3 key, fill, half;
  explicit Lights(const Frame& fr) {
    key = normalized(fr.right * -0.50 + fr.up * 0.50 - fr.forward * 0.70);
    fill = normalized(fr.right * 0.70 - fr.forward * 0.70);
    half = normalized(key - fr.forward);
  }
  Rgba shade(Colour c, Vec3 n, double alpha) const {
    const double hemi = 0.5 + 0.5 * n.y;
    const double ambient = 0.36 + 0.10 * hemi;
    const double diffuse = 0.52 * std::max(0.0, dot(n, key)) + 0.22 * std::max(0.0, dot(n, fill));
    const double spec = 0.07 * std::pow(std::max(0.0, dot(n, half)), 40.0);
    const double k = ambient + diffuse;
    return {to_byte(c.r * k + spec), to_byte(c.g * k + spec), to_byte(c.b * k + spec), to_byte(alpha)};
  }
};

/// Vertex storage reused from frame to frame: replays draw hundreds of frames of the same size,
/// and fresh multi-megabyte buffers per frame would spend most of the time in page faults.
struct Scratch {
  std::vector<Vertex> vertices;
  std::vector<Vec3> normals;
  std::vector<std::pair<int, int>> edges;
  GLuint vbo = 0;
  size_t vbo_capacity = 0;  // bytes
};

/// Draw `v` through the one vertex buffer (grown as needed, never shrunk).
void draw(Scratch& scratch, GLenum mode, const std::vector<Vertex>& v) {
  if (v.empty()) return;
  const size_t size = v.size() * sizeof(Vertex);
  if (size > scratch.vbo_capacity) {
    scratch.vbo_capacity = std::max(size, 2 * scratch.vbo_capacity);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(scratch.vbo_capacity), nullptr, GL_STREAM_DRAW);
  }
  glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(size), v.data());
  glVertexPointer(3, GL_FLOAT, sizeof(Vertex), reinterpret_cast<const void*>(offsetof(Vertex, x)));
  glColorPointer(4, GL_UNSIGNED_BYTE, sizeof(Vertex), reinterpret_cast<const void*>(offsetof(Vertex, rgba)));
  glDrawArrays(mode, 0, static_cast<GLsizei>(v.size()));
}

/// Lit triangles of one mesh (three vertices per face, two-sided).
const std::vector<Vertex>& mesh_triangles(const MeshItem& item, const Frame& fr, const Lights& lights,
                                          Scratch& scratch) {
  const SurfaceMesh& mesh = item.mesh;
  std::vector<Vec3>& vertex_normals = scratch.normals;
  if (item.shading == Shading::Smooth) {
    vertex_normals.assign(mesh.vertices.size(), Vec3{});
    for (const auto& f : mesh.faces) {
      const Vec3 n =
          cross(mesh.vertices[f[1]] - mesh.vertices[f[0]], mesh.vertices[f[2]] - mesh.vertices[f[0]]);
      for (int v : f) vertex_normals[v] += n;
    }
    for (Vec3& n : vertex_normals) n = normalized(n);
  }
  std::vector<Vertex>& out = scratch.vertices;
  out.clear();
  const double alpha = std::clamp(item.colour.a, 0.0f, 1.0f);
  for (const auto& f : mesh.faces) {
    const Vec3 a = mesh.vertices[f[0]], b = mesh.vertices[f[1]], c = mesh.vertices[f[2]];
    Vec3 n = normalized(cross(b - a, c - a));
    const Vec3 view = fr.to_eye((a + b + c) / 3.0);
    if (norm(n) == 0) n = view;
    const double side = dot(n, view) < 0 ? -1.0 : 1.0;  // light back faces as if they faced us
    for (int k = 0; k < 3; ++k) {
      Vec3 vn = item.shading == Shading::Smooth ? vertex_normals[f[k]] : n;
      if (norm(vn) == 0) vn = n;
      out.push_back(vertex(mesh.vertices[f[k]], lights.shade(item.colour, vn * side, alpha)));
    }
  }
  return out;
}

const std::vector<Vertex>& mesh_edges(const MeshItem& item, double alpha_scale, Scratch& scratch) {
  std::vector<std::pair<int, int>>& edges = scratch.edges;
  edges.clear();
  for (const auto& f : item.mesh.faces)
    for (int k = 0; k < 3; ++k)
      edges.emplace_back(std::min(f[k], f[(k + 1) % 3]), std::max(f[k], f[(k + 1) % 3]));
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  const Rgba c = bytes(item.edge_colour, alpha_scale);
  std::vector<Vertex>& out = scratch.vertices;
  out.clear();
  for (const auto& [i, j] : edges) {
    out.push_back(vertex(item.mesh.vertices[i], c));
    out.push_back(vertex(item.mesh.vertices[j], c));
  }
  return out;
}

/// Window position (internal pixels, depth in [0, 1]) of a clip-space point.
Vec3 to_window(const std::array<double, 4>& clip, const Frame& fr) {
  return {(clip[0] / clip[3] * 0.5 + 0.5) * fr.width, (clip[1] / clip[3] * 0.5 + 0.5) * fr.height,
          clip[2] / clip[3] * 0.5 + 0.5};
}

/// Clip the segment to the near plane (z >= -w); false when nothing is left.
bool clip_near(std::array<double, 4>& a, std::array<double, 4>& b) {
  const double da = a[2] + a[3], db = b[2] + b[3];
  if (da < 0 && db < 0) return false;
  if (da < 0 || db < 0) {
    const double t = da / (da - db);
    std::array<double, 4> m{};
    for (int k = 0; k < 4; ++k) m[k] = a[k] + (b[k] - a[k]) * t;
    (da < 0 ? a : b) = m;
  }
  return a[3] > 0 && b[3] > 0;
}

/// A filled disc (r0 = 0) or an annulus r0..r1 around window point c, as triangles.
void disc(std::vector<Vertex>& out, Vec3 c, double r0, double r1, const Rgba& colour) {
  if (r1 <= r0) return;
  const int n = std::clamp(static_cast<int>(std::ceil(r1 * 1.2)), 12, 96);
  auto at = [&](double r, int i) {
    const double a = 2 * kPi * (i % n) / n;
    return vertex(c.x + r * std::cos(a), c.y + r * std::sin(a), c.z, colour);
  };
  for (int i = 0; i < n; ++i) {
    if (r0 <= 0) {
      out.push_back(vertex(c.x, c.y, c.z, colour));
      out.push_back(at(r1, i));
      out.push_back(at(r1, i + 1));
    } else {
      for (const Vertex& v : {at(r0, i), at(r1, i), at(r1, i + 1), at(r0, i), at(r1, i + 1), at(r0, i + 1)})
        out.push_back(v);
    }
  }
}

/// Screen-space triangles of the lines and markers, each alpha scaled by `line_alpha(line)` or
/// `marker_alpha(marker)` (items scaled to 0 are left out).
template <class LineAlpha, class MarkerAlpha>
const std::vector<Vertex>& overlay(const Scene& scene, const Frame& fr, LineAlpha line_alpha,
                                   MarkerAlpha marker_alpha, Scratch& scratch) {
  std::vector<Vertex>& out = scratch.vertices;
  out.clear();
  auto pulled = [&](Vec3 p) { return apply(fr.view_projection, p + fr.to_eye(p) * fr.bias); };
  for (const Line& line : scene.lines) {
    const double alpha = line_alpha(line);
    if (alpha <= 0 || line.width_px <= 0) continue;
    auto ca = pulled(line.a), cb = pulled(line.b);
    if (!clip_near(ca, cb)) continue;
    const Vec3 a = to_window(ca, fr), b = to_window(cb, fr);
    const Rgba c = bytes(line.colour, alpha);
    const double hw = 0.5 * line.width_px * fr.ss;
    const double dx = b.x - a.x, dy = b.y - a.y, len = std::hypot(dx, dy);
    if (len > 1e-9) {
      const double nx = -dy / len * hw, ny = dx / len * hw;
      const Vertex q[4] = {vertex(a.x + nx, a.y + ny, a.z, c), vertex(a.x - nx, a.y - ny, a.z, c),
                           vertex(b.x - nx, b.y - ny, b.z, c), vertex(b.x + nx, b.y + ny, b.z, c)};
      for (int k : {0, 1, 2, 0, 2, 3}) out.push_back(q[k]);
    }
    disc(out, a, 0, hw, c);
    disc(out, b, 0, hw, c);
  }
  for (const Marker& m : scene.markers) {
    const double alpha = marker_alpha(m);
    if (alpha <= 0 || m.size_px <= 0) continue;
    const auto clip = pulled(m.position);
    if (clip[3] <= 0 || clip[2] < -clip[3]) continue;
    const Vec3 p = to_window(clip, fr);
    const double r = 0.5 * m.size_px * fr.ss;
    disc(out, p, 0, r, bytes(m.colour, alpha));
    disc(out, p, r, r + m.outline_px * fr.ss, bytes(m.outline, alpha));
  }
  return out;
}

void draw_ground(const Scene& scene, const Frame& fr, Scratch& scratch) {
  const Ground& g = *scene.ground;
  const double y = g.height, yb = g.height - fr.thickness;
  const Rgba top = bytes(g.colour);
  // The slab's sides fade from a slightly darker ground colour into the background, so an
  // edge-on ground (side view) reads as a floor line rather than a block.
  const Rgba rim = bytes(mix(g.colour, Colour{0, 0, 0, 1}, 0.10)), fade = bytes(scene.background);
  std::vector<Vertex>& v = scratch.vertices;
  v.clear();
  auto side = [&](Vec3 a, Vec3 b) {  // a, b: bottom corners; the top is straight above
    const Vec3 c{b.x, y, b.z}, d{a.x, y, a.z};
    for (const Vertex& p :
         {vertex(a, fade), vertex(b, fade), vertex(c, rim), vertex(a, fade), vertex(c, rim), vertex(d, rim)})
      v.push_back(p);
  };
  auto quad = [&](Vec3 a, Vec3 b, Vec3 c, Vec3 d, const Rgba& col) {
    for (Vec3 p : {a, b, c, a, c, d}) v.push_back(vertex(p, col));
  };
  const double x0 = fr.gx0, x1 = fr.gx1, z0 = fr.gz0, z1 = fr.gz1;
  // Sides first (stencil 0), then the top, which marks the stencil where shadows may fall.
  side({x0, yb, z1}, {x1, yb, z1});
  side({x1, yb, z0}, {x0, yb, z0});
  side({x1, yb, z1}, {x1, yb, z0});
  side({x0, yb, z0}, {x0, yb, z1});
  draw(scratch, GL_TRIANGLES, v);
  v.clear();
  quad({x0, y, z0}, {x0, y, z1}, {x1, y, z1}, {x1, y, z0}, top);
  glEnable(GL_STENCIL_TEST);
  glStencilFunc(GL_ALWAYS, 1, 0xff);
  glStencilOp(GL_KEEP, GL_KEEP, GL_REPLACE);
  draw(scratch, GL_TRIANGLES, v);
  glDisable(GL_STENCIL_TEST);
  glDisable(GL_POLYGON_OFFSET_FILL);

  if (g.grid_width_px > 0) {
    std::vector<Vertex>& lines = scratch.vertices;
    lines.clear();
    const Rgba gc = bytes(g.grid_colour);
    const long nx = std::lround((x1 - x0) / fr.spacing), nz = std::lround((z1 - z0) / fr.spacing);
    for (long i = 0; i <= nx; ++i) {
      const double x = x0 + i * fr.spacing;
      lines.push_back(vertex(x, y, z0, gc));
      lines.push_back(vertex(x, y, z1, gc));
    }
    for (long i = 0; i <= nz; ++i) {
      const double z = z0 + i * fr.spacing;
      lines.push_back(vertex(x0, y, z, gc));
      lines.push_back(vertex(x1, y, z, gc));
    }
    glLineWidth(static_cast<float>(g.grid_width_px * fr.ss));
    draw(scratch, GL_LINES, lines);
  }

  if (g.shadows) {
    // Opaque meshes flattened onto the ground along a fixed light direction, blended once per
    // pixel (the stencil goes 1 -> 2) so overlapping triangles do not darken twice.
    const Vec3 light = normalized({0.15, 1.0, 0.25});
    const Rgba shadow{0, 0, 0, 56};
    std::vector<Vertex>& tris = scratch.vertices;
    tris.clear();
    for (const MeshItem& item : scene.meshes) {
      if (item.colour.a < 1) continue;
      for (const auto& f : item.mesh.faces)
        for (int k : f) {
          const Vec3 p = item.mesh.vertices[k];
          const Vec3 q = p - light * ((p.y - y) / light.y);
          tris.push_back(vertex(q.x, y, q.z, shadow));
        }
    }
    glEnable(GL_STENCIL_TEST);
    glStencilFunc(GL_EQUAL, 1, 0xff);
    glStencilOp(GL_KEEP, GL_KEEP, GL_INCR);
    glEnable(GL_BLEND);
    glDepthMask(GL_FALSE);
    glDisable(GL_CULL_FACE);
    draw(scratch, GL_TRIANGLES, tris);
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
    glDisable(GL_STENCIL_TEST);
  }
}

}  // namespace

struct Renderer::Impl {
  OSMesaContext context = nullptr;
  std::vector<uint8_t> buffer;  // the colour buffer OSMesa draws into, bottom row first
  Scratch scratch;
  std::vector<unsigned> sums;
};

Renderer::Renderer() : m_impl(std::make_unique<Impl>()) {
  m_impl->context = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (!m_impl->context)
    throw Error(
        "render: OSMesaCreateContextExt(OSMESA_RGBA, depth 24, stencil 8) failed: no off-screen GL context");
}

Renderer::~Renderer() {
  if (!m_impl || !m_impl->context) return;
  if (OSMesaGetCurrentContext() == m_impl->context) OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0);
  OSMesaDestroyContext(m_impl->context);
}

Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&& other) noexcept {
  if (this != &other) {
    Renderer dying(std::move(*this));  // releases our context
    m_impl = std::move(other.m_impl);
  }
  return *this;
}

namespace {

// Sets every piece of GL state the frame uses (nothing depends on what an earlier frame left
// behind) and clears the buffers to the background; returns the background as drawn.
Colour begin_frame(const Scene& scene, const Frame& fr) {
  glViewport(0, 0, fr.width, fr.height);
  glDisable(GL_LIGHTING);
  glDisable(GL_FOG);
  glDisable(GL_CULL_FACE);
  glDisable(GL_DITHER);
  glDisable(GL_LINE_SMOOTH);
  glDisable(GL_STENCIL_TEST);
  glShadeModel(GL_SMOOTH);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glDisable(GL_BLEND);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LEQUAL);
  glDepthMask(GL_TRUE);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glEnableClientState(GL_VERTEX_ARRAY);
  glEnableClientState(GL_COLOR_ARRAY);
  // Through bytes, so the background comes out exactly as to_byte rounds it (GL's own float
  // conversion in glClear truncates some values).
  const Rgba bg_bytes = bytes(scene.background);
  const Colour bg{bg_bytes[0] / 255.0f, bg_bytes[1] / 255.0f, bg_bytes[2] / 255.0f, 1.0f};
  glClearColor(bg.r, bg.g, bg.b, 1.0f);
  glClearDepth(1.0);
  glClearStencil(0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT | GL_STENCIL_BUFFER_BIT);

  return bg;
}

// The ground and the opaque meshes, with their edges.
void draw_opaque(const Scene& scene, const Frame& fr, const Lights& lights, const Colour& bg, Scratch& scratch) {
  glMatrixMode(GL_PROJECTION);
  glLoadMatrixd(fr.projection.m.data());
  glMatrixMode(GL_MODELVIEW);
  glLoadMatrixd(fr.view.m.data());

  // Filled polygons are pushed back so edges and grid lines drawn at the same depth win.
  glPolygonOffset(1.0f, 1.0f);
  if (scene.ground) {
    if (fr.perspective) {
      const float fog[4] = {bg.r, bg.g, bg.b, 1.0f};
      glFogi(GL_FOG_MODE, GL_LINEAR);
      glFogfv(GL_FOG_COLOR, fog);
      glFogf(GL_FOG_START, static_cast<float>(fr.fog_start));
      glFogf(GL_FOG_END, static_cast<float>(fr.fog_end));
      glHint(GL_FOG_HINT, GL_NICEST);
      glEnable(GL_FOG);
    }
    glEnable(GL_POLYGON_OFFSET_FILL);
    draw_ground(scene, fr, scratch);
    glDisable(GL_FOG);
  }

  for (const MeshItem& item : scene.meshes) {
    if (item.colour.a < 1) continue;
    glEnable(GL_POLYGON_OFFSET_FILL);
    draw(scratch, GL_TRIANGLES, mesh_triangles(item, fr, lights, scratch));
    glDisable(GL_POLYGON_OFFSET_FILL);
    if (item.draw_edges && item.edge_width_px > 0) {
      glLineWidth(item.edge_width_px * fr.ss);
      draw(scratch, GL_LINES, mesh_edges(item, 1.0, scratch));
    }
  }

}

void draw_overlay(const Scene& scene, const Frame& fr, Scratch& scratch) {
  // Lines and markers in window coordinates: glOrtho(0, W, 0, H, 0, -1) maps z to window depth.
  glMatrixMode(GL_PROJECTION);
  glLoadIdentity();
  glOrtho(0, fr.width, 0, fr.height, 0, -1);
  glMatrixMode(GL_MODELVIEW);
  glLoadIdentity();
  draw(scratch, GL_TRIANGLES,
       overlay(
           scene, fr, [](const Line&) { return 1.0; }, [](const Marker&) { return 1.0; }, scratch));
  // Hidden parts, faint: only where something nearer covers them, each pixel blended once.
  glClear(GL_STENCIL_BUFFER_BIT);
  glEnable(GL_STENCIL_TEST);
  glStencilFunc(GL_EQUAL, 0, 0xff);
  glStencilOp(GL_KEEP, GL_KEEP, GL_INCR);
  glEnable(GL_BLEND);
  glDepthFunc(GL_GREATER);
  glDepthMask(GL_FALSE);
  draw(scratch, GL_TRIANGLES,
       overlay(
           scene, fr, [](const Line& l) { return std::clamp(l.hidden_opacity, 0.0f, 1.0f); },
           [](const Marker& m) { return std::clamp(m.hidden_opacity, 0.0f, 1.0f); }, scratch));
  glDepthMask(GL_TRUE);
  glDepthFunc(GL_LEQUAL);
  glDisable(GL_STENCIL_TEST);
  glDisable(GL_BLEND);

}

void draw_translucent(const Scene& scene, const Frame& fr, const Lights& lights, Scratch& scratch) {
  // Translucent meshes: only their nearest layer is blended (a depth-only pass first), which
  // reads better than a stack of overlapping shells and needs no sorting.
  glMatrixMode(GL_PROJECTION);
  glLoadMatrixd(fr.projection.m.data());
  glMatrixMode(GL_MODELVIEW);
  glLoadMatrixd(fr.view.m.data());
  for (const MeshItem& item : scene.meshes) {
    if (!(item.colour.a < 1)) continue;
    // Copied: the scratch vertices are reused between the two passes below.
    const std::vector<Vertex> tris = mesh_triangles(item, fr, lights, scratch);
    glEnable(GL_POLYGON_OFFSET_FILL);
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    draw(scratch, GL_TRIANGLES, tris);
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    glEnable(GL_BLEND);
    glDepthMask(GL_FALSE);
    glDepthFunc(GL_EQUAL);
    draw(scratch, GL_TRIANGLES, tris);
    glDepthFunc(GL_LEQUAL);
    glDisable(GL_POLYGON_OFFSET_FILL);
    if (item.draw_edges && item.edge_width_px > 0) {
      glLineWidth(item.edge_width_px * fr.ss);
      draw(scratch, GL_LINES,
           mesh_edges(item, std::max(0.5, static_cast<double>(item.colour.a)), scratch));
    }
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
  }
}

// Waits for GL and throws Error on any error it recorded.
void finish_frame() {
  glFinish();
  const GLenum gl_error = glGetError();
  if (gl_error != GL_NO_ERROR)
    throw Error("render: OpenGL error 0x" + [&] {
      char buf[16];
      std::snprintf(buf, sizeof buf, "%x", static_cast<unsigned>(gl_error));
      return std::string(buf);
    }());

}

Image downsample(const Frame& fr, const Camera& camera, const std::vector<uint8_t>& buffer, std::vector<unsigned>& sum) {
  // Box-filter ss x ss blocks; OSMesa's rows run bottom-up, the image's top-down.
  Image image;
  image.width = camera.width;
  image.height = camera.height;
  image.rgba.resize(static_cast<size_t>(image.width) * image.height * 4);
  const int ss = fr.ss, n = ss * ss;
  sum.resize(static_cast<size_t>(image.width) * 3);
  for (int y = 0; y < image.height; ++y) {
    std::fill(sum.begin(), sum.end(), 0u);
    for (int j = 0; j < ss; ++j) {
      const uint8_t* row =
          buffer.data() + static_cast<size_t>(fr.height - 1 - (y * ss + j)) * fr.width * 4;
      for (int x = 0; x < image.width; ++x)
        for (int i = 0; i < ss; ++i) {
          const uint8_t* px = row + static_cast<size_t>(x * ss + i) * 4;
          sum[x * 3 + 0] += px[0], sum[x * 3 + 1] += px[1], sum[x * 3 + 2] += px[2];
        }
    }
    for (int x = 0; x < image.width; ++x) {
      uint8_t* out = image.pixel(x, y);
      for (int k = 0; k < 3; ++k) out[k] = static_cast<uint8_t>((sum[x * 3 + k] + n / 2) / n);
      out[3] = 255;
    }
  }
  return image;
}

}  // namespace

Image Renderer::render(const Scene& scene, const Camera& camera) {
  if (!m_impl) throw Error("render: Renderer was moved from");
  validate(scene, camera);
  const Frame fr = frame_camera(scene, camera);
  Impl& im = *m_impl;
  const size_t bytes_needed = static_cast<size_t>(fr.width) * fr.height * 4;
  // A new size gets a new buffer (not a resize), so one huge frame does not pin its memory.
  if (im.buffer.size() != bytes_needed) std::vector<uint8_t>(bytes_needed).swap(im.buffer);
  if (!OSMesaMakeCurrent(im.context, im.buffer.data(), GL_UNSIGNED_BYTE, fr.width, fr.height))
    throw Error("render: OSMesaMakeCurrent failed for a " + std::to_string(fr.width) + " x " +
                std::to_string(fr.height) + " buffer");
  if (im.scratch.vbo == 0) glGenBuffers(1, &im.scratch.vbo);  // freed with the context
  glBindBuffer(GL_ARRAY_BUFFER, im.scratch.vbo);
  while (glGetError() != GL_NO_ERROR) {
  }

  const Colour bg = begin_frame(scene, fr);
  const Lights lights(fr);
  draw_opaque(scene, fr, lights, bg, im.scratch);
  draw_overlay(scene, fr, im.scratch);
  draw_translucent(scene, fr, lights, im.scratch);
  finish_frame();
  Image image = downsample(fr, camera, im.buffer, im.sums);
  for (const TextLabel& label : scene.labels)
    draw_text(image, label.x, label.y, label.text, label.colour, label.scale);
  return image;
}

}  // namespace softgait::render
