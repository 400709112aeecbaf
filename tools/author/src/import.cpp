// Model import: the format guards, assimp in a child process (isolated.h: a crash or a hang is an error),
// one welded surface, and the surface checks (import_guards.cpp, import_surface.cpp) every model passes
// before it may reach CGAL.
#include "softgait/author/import.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <utility>
#include <vector>


#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "import_parts.h"
#include "isolated.h"
#include "softgait/error.h"
#include "softgait/file_io.h"

namespace softgait::author {

using namespace import_detail;

namespace {

// An assimp file system that opens nothing: with ReadFileFromMemory only the bytes we read
// ourselves are parsed, never a side file (.mtl, external buffers) named inside the model.
class NoFileSystem : public Assimp::IOSystem {
 public:
  bool Exists(const char*) const override { return false; }
  char getOsSeparator() const override { return '/'; }
  Assimp::IOStream* Open(const char*, const char*) override { return nullptr; }
  void Close(Assimp::IOStream* stream) override { delete stream; }
};

// ---- Scene to one welded surface. ----

using Matrix = std::array<std::array<double, 4>, 4>;

Matrix to_matrix(const aiMatrix4x4& m) {
  return {{{m.a1, m.a2, m.a3, m.a4}, {m.b1, m.b2, m.b3, m.b4}, {m.c1, m.c2, m.c3, m.c4}, {m.d1, m.d2, m.d3, m.d4}}};
}

Matrix multiply(const Matrix& a, const Matrix& b) {
  Matrix r{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) r[i][j] += a[i][k] * b[k][j];
  return r;
}

double det3(const Matrix& m) {
  return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

// All meshes of the scene in world coordinates (node transforms applied), unwelded.
SurfaceMesh gather(const aiScene& scene, const std::string& name, const ImportLimits& limits) {
  SurfaceMesh out;
  long long points = 0, lines = 0, polygons = 0;
  std::vector<std::pair<const aiNode*, Matrix>> stack;
  if (scene.mRootNode) stack.push_back({scene.mRootNode, to_matrix(scene.mRootNode->mTransformation)});
  long long nodes = 0;
  while (!stack.empty()) {
    const auto [node, transform] = stack.back();
    stack.pop_back();
    if (++nodes > 1'000'000) throw Error(name, 0, "more than a million scene nodes (expected a simple model)");
    const bool mirrored = det3(transform) < 0;
    for (unsigned k = 0; k < node->mNumMeshes; ++k) {
      if (node->mMeshes[k] >= scene.mNumMeshes)
        throw Error(name, 0, "scene node refers to mesh " + count_str(node->mMeshes[k]) + " of " +
                                 count_str(scene.mNumMeshes) + " (expected a valid scene)");
      const aiMesh& mesh = *scene.mMeshes[node->mMeshes[k]];
      if (static_cast<long long>(out.vertices.size()) + mesh.mNumVertices > limits.max_vertices)
        throw Error(name, 0, "more than " + count_str(limits.max_vertices) + " vertices (the import limit)");
      if (static_cast<long long>(out.faces.size()) + mesh.mNumFaces > limits.max_faces)
        throw Error(name, 0, "more than " + count_str(limits.max_faces) + " faces (the import limit)");
      if (mesh.mNumVertices > 0 && !mesh.mVertices)
        throw Error(name, 0, "mesh without vertex positions (expected a triangle surface)");
      const int base = static_cast<int>(out.vertices.size());
      for (unsigned i = 0; i < mesh.mNumVertices; ++i) {
        const aiVector3D& v = mesh.mVertices[i];
        const double p[4] = {v.x, v.y, v.z, 1.0};
        Vec3 q;
        for (int r = 0; r < 3; ++r) q[r] = transform[r][0] * p[0] + transform[r][1] * p[1] + transform[r][2] * p[2] + transform[r][3];
        out.vertices.push_back(q);
      }
      for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
        const aiFace& face = mesh.mFaces[f];
        if (face.mNumIndices == 1) { ++points; continue; }
        if (face.mNumIndices == 2) { ++lines; continue; }
        if (face.mNumIndices != 3) { ++polygons; continue; }
        std::array<int, 3> t{};
        for (int c = 0; c < 3; ++c) {
          if (face.mIndices[c] >= mesh.mNumVertices)
            throw Error(name, 0, "face " + count_str(f) + " has vertex index " + count_str(face.mIndices[c]) +
                                     " out of range (expected below " + count_str(mesh.mNumVertices) + ")");
          t[c] = base + static_cast<int>(face.mIndices[c]);
        }
        if (mirrored) std::swap(t[1], t[2]);
        out.faces.push_back(t);
      }
    }
    for (unsigned c = node->mNumChildren; c-- > 0;)
      stack.push_back({node->mChildren[c], multiply(transform, to_matrix(node->mChildren[c]->mTransformation))});
  }
  if (points + lines + polygons > 0)
    throw Error(name, 0, "contains " + count_str(points) + " points, " + count_str(lines) + " lines and " +
                             count_str(polygons) + " untriangulated polygons (expected triangle faces only)");
  return out;
}

}  // namespace

// assimp's readers, run in this process: the whole scene gathered into one unwelded surface.
SurfaceMesh read_with_assimp(const std::string& bytes, const std::string& ext, const std::string& path,
                             const ImportLimits& limits) {
  Assimp::Importer importer;
  importer.SetIOHandler(new NoFileSystem);  // the importer owns it
  importer.SetPropertyBool(AI_CONFIG_IMPORT_NO_SKELETON_MESHES, true);
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_ValidateDataStructure;
  const aiScene* scene = nullptr;
  try {
    scene = importer.ReadFileFromMemory(bytes.data(), bytes.size(), flags, ext.c_str());
  } catch (const std::exception& e) {
    throw Error(path, 0, std::string("cannot be read: ") + one_line(e.what()) + " (expected a valid ." + ext + " file)");
  }
  if (!scene)
    throw Error(path, 0, "cannot be read as ." + ext + ": " + one_line(importer.GetErrorString()) +
                             " (expected a valid ." + ext + " file)");
  if (scene->mNumMeshes == 0 || !scene->mRootNode)
    throw Error(path, 0, "contains no meshes (expected a closed triangle surface)");

  SurfaceMesh raw = gather(*scene, path, limits);
  importer.FreeScene();
  return raw;
}

// ---- assimp in a child process. ----
// The guards above refuse what fuzzing found, but assimp 5.2.5 has more ways to crash than a
// guard can know (segfaults in the OBJ reader, an ai_assert abort in its triangulation on a
// malformed PLY face list, found by fuzz_import): the reader runs in a forked child (isolated.h).
// A child that dies, or does not finish within limits.max_import_seconds, is an error naming the
// file, not a crash or a hang.
SurfaceMesh read_isolated(const std::string& bytes, const std::string& ext, const std::string& path,
                          const ImportLimits& limits) {
  const isolated::Task task{path, "assimp", "reading it", " (expected a valid ." + ext + " file)",
                            limits.max_import_seconds};
  const std::string reply = isolated::run(task, [&] {
    isolated::Writer out;
    out.put(read_with_assimp(bytes, ext, path, limits));
    return std::move(out).bytes();
  });
  SurfaceMesh raw;
  isolated::Reader in(reply);
  if (!in.get(raw) || !in.done()) throw Error(path, 0, "assimp's reader sent a malformed result" + task.expected);
  return raw;
}

SurfaceMesh import_model(const std::string& path, const ImportLimits& limits, const RepairOptions& repair,
                         RepairReport* report) {
  if (report) *report = RepairReport{to_string(repair.mode), {}, 0, 0};
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw Error(path, 0, "is a directory (expected a model file such as .obj, .off, .stl or .ply)");
  const std::string ext = extension_of(path);
  if (ext.empty())
    throw Error(path, 0, "has no file extension (expected .obj, .off, .stl, .ply or another format assimp reads)");
  Assimp::Importer importer;
  if (!importer.IsExtensionSupported("." + ext))
    throw Error(path, 0, "unsupported file type '" + ext + "' (expected a format assimp reads, e.g. .obj, .off, .stl, .ply)");
  std::string bytes = read_file(path, limits.max_file_bytes);
  if (bytes.empty()) throw Error(path, 0, "file is empty (expected a 3D model such as .obj, .off, .stl or .ply)");
  if (ext == "off" || looks_like_off(bytes)) {
    std::vector<long> original_line;
    bytes = off_without_comments(bytes, &original_line);
    guard_off_lines(bytes, path, limits, original_line);
  }
  if (ext == "ply" || bytes.compare(0, 3, "ply") == 0) guard_ply(bytes, path, limits);
  if (ext == "stl") guard_stl(bytes, path, limits);
  if (ext == "obj") guard_obj(bytes, path, limits);

  SurfaceMesh raw = read_isolated(bytes, ext, path, limits);
  if (raw.faces.empty()) throw Error(path, 0, "contains no triangles (expected a closed triangle surface)");
  check_coordinates(raw, path, limits);  // before welding: NaN has no order
  const SurfaceMesh welded = weld(raw);
  if (repair.mode != RepairMode::Wrap) {  // wrap always; fix only a surface that fails the checks
    try {
      SurfaceMesh mesh = welded;
      check_elements(mesh, path, limits);
      check_topology(mesh, path);
      double volume = signed_volume(mesh);
      if (volume < 0) {  // consistently inward (e.g. a clockwise exporter): flip every face
        for (auto& t : mesh.faces) std::swap(t[1], t[2]);
        volume = -volume;
      }
      check_volume(mesh, path, volume, true);
      return mesh;
    } catch (const Error&) {
      if (repair.mode == RepairMode::Off) throw;
    }
  }
  // CGAL's repairs and wrap in a child too: CGAL's failures on some inputs are aborts and hangs.
  const isolated::Task task{path, "CGAL", "repairing it (--repair " + to_string(repair.mode) + ")",
                            " (expected a model CGAL repairs; try --repair off to see its defects)",
                            repair.max_seconds};
  const std::string reply = isolated::run(task, [&] {
    RepairReport r;
    SurfaceMesh repaired = repair_surface(welded, repair, path, &r);
    isolated::Writer out;
    out.put(repaired);
    out.put(r.mode);
    out.put<std::uint64_t>(r.actions.size());
    for (const std::string& a : r.actions) out.put(a);
    out.put(r.hausdorff_ratio);
    out.put(r.volume_change);
    return std::move(out).bytes();
  });
  isolated::Reader in(reply);
  SurfaceMesh repaired;
  RepairReport r;
  std::uint64_t actions = 0;
  bool ok = in.get(repaired) && in.get(r.mode) && in.get(actions) && actions <= reply.size();
  for (std::uint64_t i = 0; ok && i < actions; ++i) ok = in.get(r.actions.emplace_back());
  ok = ok && in.get(r.hausdorff_ratio) && in.get(r.volume_change) && in.done();
  if (!ok) throw Error(path, 0, "the repair sent a malformed result" + task.expected);
  if (report) *report = r;
  return repaired;
}

}  // namespace softgait::author
