#include "softgait/formats.h"

#include <algorithm>
#include <charconv>
#include <set>
#include <unordered_set>

#include "softgait/error.h"
#include "softgait/file_io.h"
#include "text_reader.h"

namespace softgait {

using detail::TextReader;

std::string format_double(double value) {
  char buf[64];
  auto [p, ec] = std::to_chars(buf, buf + sizeof buf, value);
  if (ec != std::errc()) throw Error("cannot format number");
  return std::string(buf, p);
}

namespace {

void append_vec(std::string& out, Vec3 v) {
  out += format_double(v.x);
  out += ' ';
  out += format_double(v.y);
  out += ' ';
  out += format_double(v.z);
}

// A header line "<magic> <version>".
void read_header(TextReader& r, const std::string& magic, int version) {
  std::vector<std::string_view> t;
  r.expect_line(t, "header '" + magic + " " + std::to_string(version) + "'");
  if (t[0] != magic) r.fail("expected header '" + magic + " " + std::to_string(version) + "', found '" +
                            std::string(t[0]) + "'");
  if (t.size() != 2) r.fail("expected header '" + magic + " " + std::to_string(version) + "'");
  long long v = r.to_int(t[1], "format version");
  if (v != version)
    r.fail("unsupported " + magic + " version " + std::to_string(v) + ", expected " + std::to_string(version));
}

// A section line "<keyword> <count>" with 0 <= count <= limit, and count plausible for the file size.
long long read_count(TextReader& r, const std::string& keyword, long long limit, long long min_bytes_per_item) {
  std::vector<std::string_view> t;
  r.expect_line(t, "'" + keyword + " <count>'");
  if (t[0] != keyword) r.fail("expected '" + keyword + " <count>', found '" + std::string(t[0]) + "'");
  r.expect_count(t, 2, "'" + keyword + " <count>'");
  long long n = r.to_int(t[1], keyword + " count");
  if (n < 0) r.fail(keyword + " count " + std::to_string(n) + " is negative");
  if (n > limit) r.fail(keyword + " count " + std::to_string(n) + " exceeds the limit of " + std::to_string(limit));
  if (n * min_bytes_per_item > static_cast<long long>(r.size()))
    r.fail(keyword + " count " + std::to_string(n) + " does not fit in a file of " + std::to_string(r.size()) +
           " bytes (truncated file or wrong count)");
  return n;
}

void expect_end(TextReader& r, const std::string& after) {
  std::vector<std::string_view> t;
  if (r.next(t)) r.fail("unexpected content after the " + after + " (wrong count?)");
}

}  // namespace

// ---------------------------------------------------------------------------------------------- .tet

std::string format_tet(const TetMesh& mesh) {
  std::string out = "softgait-tet 1\n";
  out += "vertices " + std::to_string(mesh.vertices.size()) + "\n";
  for (const Vec3& v : mesh.vertices) {
    append_vec(out, v);
    out += '\n';
  }
  out += "tets " + std::to_string(mesh.tets.size()) + "\n";
  for (const auto& t : mesh.tets)
    out += std::to_string(t[0]) + ' ' + std::to_string(t[1]) + ' ' + std::to_string(t[2]) + ' ' +
           std::to_string(t[3]) + '\n';
  return out;
}

TetMesh parse_tet(const std::string& text, const std::string& file, const ReadLimits& limits) {
  TextReader r(text, file);
  read_header(r, "softgait-tet", 1);
  TetMesh mesh;
  std::vector<std::string_view> t;
  long long nv = read_count(r, "vertices", limits.max_vertices, 6);
  mesh.vertices.reserve(static_cast<size_t>(nv));
  for (long long i = 0; i < nv; ++i) {
    r.expect_line(t, "vertex " + std::to_string(i) + " (x y z)");
    r.expect_count(t, 3, "vertex " + std::to_string(i) + " as x y z");
    mesh.vertices.push_back({r.to_double(t[0], "vertex " + std::to_string(i) + " x"),
                             r.to_double(t[1], "vertex " + std::to_string(i) + " y"),
                             r.to_double(t[2], "vertex " + std::to_string(i) + " z")});
  }
  long long nt = read_count(r, "tets", limits.max_elements, 8);
  mesh.tets.reserve(static_cast<size_t>(nt));
  std::vector<char> used(static_cast<size_t>(nv), 0);
  std::set<std::array<int, 4>> seen;
  for (long long i = 0; i < nt; ++i) {
    const std::string what = "tet " + std::to_string(i);
    r.expect_line(t, what + " (4 vertex indices)");
    r.expect_count(t, 4, what + " as 4 vertex indices");
    std::array<int, 4> tet{};
    for (int k = 0; k < 4; ++k) {
      long long idx = r.to_int(t[k], what + " index");
      if (idx < 0 || idx >= nv)
        r.fail(what + ": vertex index " + std::to_string(idx) + " out of range (mesh has " + std::to_string(nv) +
               " vertices)");
      tet[k] = static_cast<int>(idx);
      used[static_cast<size_t>(idx)] = 1;
    }
    std::array<int, 4> key = tet;
    std::sort(key.begin(), key.end());
    if (std::adjacent_find(key.begin(), key.end()) != key.end()) r.fail(what + ": repeats a vertex");
    if (!seen.insert(key).second) r.fail(what + ": duplicate of an earlier tet");
    double v6 = tet_volume6(mesh.vertices[tet[0]], mesh.vertices[tet[1]], mesh.vertices[tet[2]], mesh.vertices[tet[3]]);
    if (!(v6 > 0)) r.fail(what + ": not positively oriented (signed volume " + format_double(v6 / 6) + ", expected > 0)");
    mesh.tets.push_back(tet);
  }
  expect_end(r, "tets");
  for (long long i = 0; i < nv; ++i)
    if (!used[static_cast<size_t>(i)]) throw Error(file, 0, "vertex " + std::to_string(i) + " is used by no tet");
  return mesh;
}

TetMesh read_tet(const std::string& path, const ReadLimits& limits) {
  return parse_tet(read_file(path, limits.max_file_bytes), path, limits);
}
void write_tet(const std::string& path, const TetMesh& mesh) { write_file_atomic(path, format_tet(mesh)); }

// ------------------------------------------------------------------------------------ .muscles.txt

std::string format_muscles(const std::vector<Muscle>& muscles) {
  std::string out = "softgait-muscles 2\n";
  out += "# name vertex_a vertex_b anchor_a(x y z) anchor_b(x y z) strength_scale(at Poisson ratio 0, 0.25, 0.45)\n";
  out += "muscles " + std::to_string(muscles.size()) + "\n";
  for (const Muscle& m : muscles) {
    out += m.name + ' ' + std::to_string(m.vertices[0]) + ' ' + std::to_string(m.vertices[1]) + ' ';
    append_vec(out, m.anchors[0]);
    out += ' ';
    append_vec(out, m.anchors[1]);
    for (double s : m.strength_scale) out += ' ' + format_double(s);
    out += '\n';
  }
  return out;
}

std::vector<Muscle> parse_muscles(const std::string& text, const std::string& file, long long vertex_count) {
  TextReader r(text, file);
  {
    // Version 1 had no strength calibration: a file without muscles reads the same, any other
    // says how to get a current one.
    TextReader peek(text, file);
    std::vector<std::string_view> t;
    if (peek.next(t) && t.size() == 2 && t[0] == "softgait-muscles" && t[1] == "1") {
      std::vector<std::string_view> count;
      if (peek.next(count) && count.size() == 2 && count[0] == "muscles" && count[1] == "0" && !peek.next(count))
        return {};
      peek.fail_at(1, "softgait-muscles version 1 has no muscle strength calibration (expected version 2: rebuild "
                      "the bundle with 'softgait-author build SPEC -o BUNDLE')");
    }
  }
  read_header(r, "softgait-muscles", 2);
  long long n = read_count(r, "muscles", 100000, 24);
  std::vector<Muscle> muscles;
  muscles.reserve(static_cast<size_t>(n));
  std::vector<std::string_view> t;
  std::set<std::string> names;
  std::set<std::pair<int, int>> pairs;
  for (long long i = 0; i < n; ++i) {
    std::string what = "muscle " + std::to_string(i);
    r.expect_line(t, what + " (name a b ax ay az bx by bz s0 s1 s2)");
    r.expect_count(t, 12, what + " as name a b ax ay az bx by bz s0 s1 s2");
    Muscle m;
    m.name = std::string(t[0]);
    what = "muscle \"" + m.name + "\"";
    if (!is_valid_muscle_name(m.name))
      r.fail(what + ": invalid name, expected 1-64 characters of A-Z a-z 0-9 _ . -");
    if (!names.insert(m.name).second) r.fail(what + ": duplicate name");
    for (int k = 0; k < 2; ++k) {
      long long idx = r.to_int(t[1 + k], what + " vertex");
      if (idx < 0 || idx >= vertex_count)
        r.fail(what + ": vertex " + std::to_string(idx) + " out of range (mesh has " + std::to_string(vertex_count) +
               " vertices)");
      m.vertices[k] = static_cast<int>(idx);
    }
    if (m.vertices[0] == m.vertices[1]) r.fail(what + ": both ends are vertex " + std::to_string(m.vertices[0]));
    if (!pairs.insert({std::min(m.vertices[0], m.vertices[1]), std::max(m.vertices[0], m.vertices[1])}).second)
      r.fail(what + ": joins the same two vertices as an earlier muscle");
    for (int k = 0; k < 2; ++k)
      m.anchors[k] = {r.to_double(t[3 + 3 * k], what + " anchor"), r.to_double(t[4 + 3 * k], what + " anchor"),
                      r.to_double(t[5 + 3 * k], what + " anchor")};
    for (int k = 0; k < 3; ++k) {
      m.strength_scale[k] = r.to_double(t[9 + k], what + " strength scale");
      if (!(m.strength_scale[k] > 0))
        r.fail(what + ": strength scale " + std::string(t[9 + k]) + ", expected a positive number");
    }
    muscles.push_back(std::move(m));
  }
  expect_end(r, "muscles");
  return muscles;
}

std::vector<Muscle> read_muscles(const std::string& path, long long vertex_count) {
  return parse_muscles(read_file(path, 64LL << 20), path, vertex_count);
}
void write_muscles(const std::string& path, const std::vector<Muscle>& muscles) {
  write_file_atomic(path, format_muscles(muscles));
}

// ------------------------------------------------------------------------------------------- .obj

std::string format_obj(const SurfaceMesh& mesh) {
  std::string out = "# softgait surface: " + std::to_string(mesh.vertices.size()) + " vertices, " +
                    std::to_string(mesh.faces.size()) + " faces\n";
  for (const Vec3& v : mesh.vertices) {
    out += "v ";
    append_vec(out, v);
    out += '\n';
  }
  for (const auto& f : mesh.faces)
    out += "f " + std::to_string(f[0] + 1) + ' ' + std::to_string(f[1] + 1) + ' ' + std::to_string(f[2] + 1) + '\n';
  return out;
}

SurfaceMesh parse_obj(const std::string& text, const std::string& file, const ReadLimits& limits) {
  TextReader r(text, file);
  SurfaceMesh mesh;
  std::vector<std::string_view> t;
  std::vector<std::pair<long, std::array<long long, 3>>> faces;
  while (r.next(t)) {
    if (t[0] == "v") {
      r.expect_count(t, 4, "'v x y z'");
      if (static_cast<long long>(mesh.vertices.size()) >= limits.max_vertices)
        r.fail("more than " + std::to_string(limits.max_vertices) + " vertices");
      mesh.vertices.push_back({r.to_double(t[1], "vertex x"), r.to_double(t[2], "vertex y"),
                               r.to_double(t[3], "vertex z")});
    } else if (t[0] == "f") {
      r.expect_count(t, 4, "a triangle 'f a b c'");
      if (static_cast<long long>(faces.size()) >= limits.max_elements)
        r.fail("more than " + std::to_string(limits.max_elements) + " faces");
      std::array<long long, 3> f{};
      for (int k = 0; k < 3; ++k) f[k] = r.to_int(t[1 + k], "face index");
      faces.push_back({r.line(), f});
    } else {
      r.fail("unexpected '" + std::string(t[0]) + "', expected 'v' or 'f' lines");
    }
  }
  const long long nv = static_cast<long long>(mesh.vertices.size());
  for (const auto& [line, f] : faces) {
    std::array<int, 3> face{};
    for (int k = 0; k < 3; ++k) {
      if (f[k] < 1 || f[k] > nv)
        r.fail_at(line, "face index " + std::to_string(f[k]) + " out of range (1.." + std::to_string(nv) + ")");
      face[k] = static_cast<int>(f[k] - 1);
    }
    if (face[0] == face[1] || face[1] == face[2] || face[0] == face[2]) r.fail_at(line, "face repeats a vertex");
    mesh.faces.push_back(face);
  }
  return mesh;
}

SurfaceMesh read_obj(const std::string& path, const ReadLimits& limits) {
  return parse_obj(read_file(path, limits.max_file_bytes), path, limits);
}
void write_obj(const std::string& path, const SurfaceMesh& mesh) { write_file_atomic(path, format_obj(mesh)); }

// -------------------------------------------------------------------------------------- interop

std::string format_tetgen_node(const TetMesh& mesh) {
  std::string out = std::to_string(mesh.vertices.size()) + " 3 0 0\n";
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    out += std::to_string(i) + ' ';
    append_vec(out, mesh.vertices[i]);
    out += '\n';
  }
  return out;
}

std::string format_tetgen_ele(const TetMesh& mesh) {
  std::string out = std::to_string(mesh.tets.size()) + " 4 0\n";
  for (size_t i = 0; i < mesh.tets.size(); ++i) {
    const auto& t = mesh.tets[i];
    out += std::to_string(i) + ' ' + std::to_string(t[0]) + ' ' + std::to_string(t[1]) + ' ' + std::to_string(t[2]) +
           ' ' + std::to_string(t[3]) + '\n';
  }
  return out;
}

std::string format_vtk(const TetMesh& mesh, const std::vector<Muscle>& muscles) {
  std::string out = "# vtk DataFile Version 3.0\nsoftgait tet mesh\nASCII\nDATASET UNSTRUCTURED_GRID\n";
  out += "POINTS " + std::to_string(mesh.vertices.size()) + " double\n";
  for (const Vec3& v : mesh.vertices) {
    append_vec(out, v);
    out += '\n';
  }
  const size_t cells = mesh.tets.size() + muscles.size();
  out += "CELLS " + std::to_string(cells) + ' ' + std::to_string(mesh.tets.size() * 5 + muscles.size() * 3) + '\n';
  for (const auto& t : mesh.tets)
    out += "4 " + std::to_string(t[0]) + ' ' + std::to_string(t[1]) + ' ' + std::to_string(t[2]) + ' ' +
           std::to_string(t[3]) + '\n';
  for (const Muscle& m : muscles)
    out += "2 " + std::to_string(m.vertices[0]) + ' ' + std::to_string(m.vertices[1]) + '\n';
  out += "CELL_TYPES " + std::to_string(cells) + '\n';
  for (size_t i = 0; i < mesh.tets.size(); ++i) out += "10\n";  // VTK_TETRA
  for (size_t i = 0; i < muscles.size(); ++i) out += "3\n";     // VTK_LINE
  out += "CELL_DATA " + std::to_string(cells) + "\nSCALARS is_muscle int 1\nLOOKUP_TABLE default\n";
  for (size_t i = 0; i < cells; ++i) out += i < mesh.tets.size() ? "0\n" : "1\n";
  out += "SCALARS muscle_index int 1\nLOOKUP_TABLE default\n";
  for (size_t i = 0; i < cells; ++i)
    out += (i < mesh.tets.size() ? std::string("-1") : std::to_string(i - mesh.tets.size())) + '\n';
  return out;
}

std::string format_vtu(const std::vector<Vec3>& positions, const TetMesh& mesh, const std::vector<Muscle>& muscles,
                       const VtkData& data) {
  const size_t points = positions.size(), cells = mesh.tets.size() + muscles.size();
  if (points != mesh.vertices.size())
    throw Error("format_vtu: " + std::to_string(points) + " positions for " + std::to_string(mesh.vertices.size()) +
                " vertices");
  std::string out =
      "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" "
      "header_type=\"UInt64\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"" +
      std::to_string(points) + "\" NumberOfCells=\"" + std::to_string(cells) + "\">\n";
  out += "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (const Vec3& v : positions) {
    append_vec(out, v);
    out += '\n';
  }
  out += "</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  for (const auto& t : mesh.tets)
    out += std::to_string(t[0]) + ' ' + std::to_string(t[1]) + ' ' + std::to_string(t[2]) + ' ' + std::to_string(t[3]) + '\n';
  for (const Muscle& m : muscles) out += std::to_string(m.vertices[0]) + ' ' + std::to_string(m.vertices[1]) + '\n';
  out += "</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  long long offset = 0;
  for (size_t i = 0; i < cells; ++i) out += std::to_string(offset += i < mesh.tets.size() ? 4 : 2) + '\n';
  out += "</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n";
  for (size_t i = 0; i < cells; ++i) out += i < mesh.tets.size() ? "10\n" : "3\n";  // VTK_TETRA, VTK_LINE
  out += "</DataArray>\n</Cells>\n<PointData>\n";
  for (const auto& [name, values] : data.point_vectors) {
    if (values.size() != points) throw Error("format_vtu: point data \"" + name + "\" has the wrong length");
    out += "<DataArray type=\"Float64\" Name=\"" + name + "\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (const Vec3& v : values) {
      append_vec(out, v);
      out += '\n';
    }
    out += "</DataArray>\n";
  }
  out += "</PointData>\n<CellData>\n<DataArray type=\"Int32\" Name=\"muscle_index\" format=\"ascii\">\n";
  for (size_t i = 0; i < cells; ++i)
    out += (i < mesh.tets.size() ? std::string("-1") : std::to_string(i - mesh.tets.size())) + '\n';
  out += "</DataArray>\n";
  for (const auto& [name, values] : data.cell_scalars) {
    if (values.size() != cells) throw Error("format_vtu: cell data \"" + name + "\" has the wrong length");
    out += "<DataArray type=\"Float64\" Name=\"" + name + "\" format=\"ascii\">\n";
    for (double v : values) out += format_double(v) + '\n';
    out += "</DataArray>\n";
  }
  return out + "</CellData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";
}

std::string format_vtk_muscle_names(const std::vector<Muscle>& muscles) {
  std::string csv = "muscle_index,name,vertex_a,vertex_b\n";
  for (size_t m = 0; m < muscles.size(); ++m)
    csv += std::to_string(m) + "," + muscles[m].name + "," + std::to_string(muscles[m].vertices[0]) + "," +
           std::to_string(muscles[m].vertices[1]) + "\n";
  return csv;
}

std::string format_pvd(const std::vector<std::pair<double, std::string>>& frames) {
  std::string out = "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n";
  for (const auto& [time, file] : frames)
    out += "<DataSet timestep=\"" + format_double(time) + "\" part=\"0\" file=\"" + file + "\"/>\n";
  return out + "</Collection>\n</VTKFile>\n";
}

}  // namespace softgait
