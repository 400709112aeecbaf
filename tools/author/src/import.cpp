// Model import: the format guards, assimp in a child process (isolated: a crash or a hang is an error),
// one welded surface, and the surface checks (import_guards.cpp, import_surface.cpp) every model passes
// before it may reach CGAL.
#include "softgait/author/import.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <csignal>
#include <cerrno>
#include <chrono>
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

#include <fcntl.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "import_parts.h"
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
// malformed PLY face list, found by fuzz_import): the reader runs in a forked child, which sends
// the surface (or its one-line error) back through a pipe. A child that dies, or does not
// finish within limits.max_import_seconds, is an error naming the file, not a crash or a hang.

void put_bytes(std::string& out, const void* data, std::size_t n) { out.append(static_cast<const char*>(data), n); }

bool write_all(int fd, const std::string& data) {
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

// Message: 'M', vertex count, face count (uint64), then the doubles and ints; or 'E' and the text.
std::string encode(const SurfaceMesh& m) {
  std::string out = "M";
  const std::uint64_t nv = m.vertices.size(), nf = m.faces.size();
  put_bytes(out, &nv, sizeof nv);
  put_bytes(out, &nf, sizeof nf);
  for (const Vec3& v : m.vertices) {
    const double xyz[3] = {v.x, v.y, v.z};
    put_bytes(out, xyz, sizeof xyz);
  }
  for (const auto& f : m.faces) put_bytes(out, f.data(), 3 * sizeof(int));
  return out;
}

bool decode(const std::string& in, SurfaceMesh& m) {
  std::uint64_t nv = 0, nf = 0;
  if (in.size() < 17) return false;
  std::memcpy(&nv, in.data() + 1, 8);
  std::memcpy(&nf, in.data() + 9, 8);
  if (nv > (in.size() - 17) / 24 || nf > (in.size() - 17) / 12 || in.size() != 17 + 24 * nv + 12 * nf) return false;
  const char* p = in.data() + 17;
  m.vertices.resize(nv);
  for (Vec3& v : m.vertices) {
    double xyz[3];
    std::memcpy(xyz, p, sizeof xyz);
    p += sizeof xyz;
    v = Vec3{xyz[0], xyz[1], xyz[2]};
  }
  m.faces.resize(nf);
  for (auto& f : m.faces) {
    std::memcpy(f.data(), p, 3 * sizeof(int));
    p += 3 * sizeof(int);
  }
  return true;
}

SurfaceMesh read_isolated(const std::string& bytes, const std::string& ext, const std::string& path,
                          const ImportLimits& limits) {
  const std::string expected = " (expected a valid ." + ext + " file)";
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) throw Error(path, 0, std::string("cannot start the model reader: ") + std::strerror(errno));
  // The child's stderr (assimp prints its assertion failures there) goes to a memory file, so
  // the user sees one line, which quotes the first line of it when the child died.
  const int err_fd = ::memfd_create("softgait-assimp-stderr", MFD_CLOEXEC);
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int err = errno;
    ::close(fds[0]);
    ::close(fds[1]);
    if (err_fd >= 0) ::close(err_fd);
    throw Error(path, 0, std::string("cannot start the model reader: ") + std::strerror(err));
  }
  if (pid == 0) {  // child: read, send, and leave without running the parent's exit handlers
    ::close(fds[0]);
    if (err_fd >= 0) ::dup2(err_fd, STDERR_FILENO);
    std::string message;
    try {
      message = encode(read_with_assimp(bytes, ext, path, limits));
    } catch (const std::exception& e) {
      message = std::string("E") + e.what();
    } catch (...) {
      message = "E" + path + ": cannot be read: unknown exception from assimp" + expected;
    }
    ::_exit(write_all(fds[1], message) ? 0 : 1);
  }
  ::close(fds[1]);
  std::string reply;
  bool timed_out = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(limits.max_import_seconds);
  char buffer[1 << 16];
  for (;;) {
    const double left = std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd pfd{fds[0], POLLIN, 0};
    const int ready = ::poll(&pfd, 1, static_cast<int>(std::min(left * 1000.0 + 1, 60000.0)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) continue;
    const ssize_t n = ::read(fds[0], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // end of the reply (or a read error: the status below says which)
    reply.append(buffer, static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  std::string said;  // the first line the child wrote to stderr
  if (err_fd >= 0) {
    char text[512];
    const ssize_t n = ::pread(err_fd, text, sizeof text, 0);
    if (n > 0) said.assign(text, static_cast<std::size_t>(n));
    ::close(err_fd);
    said = one_line(said.substr(0, said.find('\n')));
    if (said.size() > 200) said = said.substr(0, 200) + "...";
  }
  if (timed_out)
    throw Error(path, 0, "assimp did not finish reading it within " + fmt_seconds(limits.max_import_seconds) +
                             " s (expected a model it reads in time)");
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* name = sigabbrev_np(sig);
    throw Error(path, 0, std::string("assimp crashed reading it (signal ") + (name ? "SIG" + std::string(name) : std::to_string(sig)) +
                             (said.empty() ? "" : ": " + said) + ")" + expected);
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || reply.empty())
    throw Error(path, 0, "the model reader ended without a result (exit status " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                             (said.empty() ? "" : ": " + said) + ")" + expected);
  if (reply[0] == 'E') throw Error(reply.substr(1));
  SurfaceMesh raw;
  if (reply[0] != 'M' || !decode(reply, raw)) throw Error(path, 0, "the model reader sent a malformed result" + expected);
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
  const std::string bytes = read_file(path, limits.max_file_bytes);
  if (bytes.empty()) throw Error(path, 0, "file is empty (expected a 3D model such as .obj, .off, .stl or .ply)");
  if (ext == "off" || looks_like_off(bytes)) guard_off(bytes, path, limits);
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
  RepairReport r;
  SurfaceMesh repaired = repair_surface(welded, repair, path, &r);
  if (report) *report = r;
  return repaired;
}

}  // namespace softgait::author
