#pragma once
// Work that third-party code may crash or hang on (assimp's readers, CGAL's wrap and mesher) runs
// in a forked child, which sends its result back as bytes through a pipe. Internal to
// softgait::author.
#include <cstdint>
#include <cstring>
#include <functional>
#include <string>
#include <type_traits>
#include <vector>

#include "softgait/geometry.h"

namespace softgait::author::isolated {

/// What a child is doing, for the errors: "assimp" "reading it" (within `seconds`), `expected`
/// the parenthesised end of each error line, e.g. " (expected a valid .ply file)".
struct Task {
  std::string name;      ///< the file the errors name
  std::string who;       ///< "assimp", "CGAL"
  std::string doing;     ///< "reading it", "meshing it"
  std::string expected;  ///< " (expected ...)"
  double seconds = 300;  ///< wall time before the child is killed
};

/// The bytes `work` returns in a forked child. The child's Error (what it throws) is rethrown here;
/// a child that crashes, exits without a result or outlives task.seconds is an Error naming
/// task.name (quoting the first line the child wrote to stderr, which goes to memory, not the
/// terminal). The child works in a private temporary directory (CGAL writes files such as
/// "dump-bug.mesh" into the working directory when it fails), removed afterwards, and dies with
/// the parent. Call it only while the process has one thread (fork copies only the caller's).
std::string run(const Task& task, const std::function<std::string()>& work);

/// Plain values and vectors of them in the bytes run() carries.
class Writer {
 public:
  template <class T>
  void put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    m_bytes.append(reinterpret_cast<const char*>(&value), sizeof value);
  }
  template <class T>
  void put(const std::vector<T>& values) {
    static_assert(std::is_trivially_copyable_v<T>);
    put<std::uint64_t>(values.size());
    m_bytes.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
  }
  void put(const std::string& text) { put(std::vector<char>(text.begin(), text.end())); }
  void put(const SurfaceMesh& mesh) {
    put(mesh.vertices);
    put(mesh.faces);
  }
  void put(const TetMesh& mesh) {
    put(mesh.vertices);
    put(mesh.tets);
  }
  std::string bytes() && { return std::move(m_bytes); }

 private:
  std::string m_bytes;
};

/// Reads what a Writer wrote, in the same order; false once the bytes run short.
class Reader {
 public:
  explicit Reader(const std::string& bytes) : m_bytes(bytes) {}  ///< `bytes` must outlive the Reader
  explicit Reader(std::string&&) = delete;
  template <class T>
  bool get(T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (m_bytes.size() - m_at < sizeof value) return false;
    std::memcpy(&value, m_bytes.data() + m_at, sizeof value);
    m_at += sizeof value;
    return true;
  }
  template <class T>
  bool get(std::vector<T>& values) {
    static_assert(std::is_trivially_copyable_v<T>);
    std::uint64_t n = 0;
    if (!get(n) || n > (m_bytes.size() - m_at) / sizeof(T)) return false;
    values.resize(n);
    if (n > 0) std::memcpy(values.data(), m_bytes.data() + m_at, n * sizeof(T));
    m_at += n * sizeof(T);
    return true;
  }
  bool get(std::string& text) {
    std::vector<char> chars;
    if (!get(chars)) return false;
    text.assign(chars.begin(), chars.end());
    return true;
  }
  bool get(SurfaceMesh& mesh) { return get(mesh.vertices) && get(mesh.faces); }
  bool get(TetMesh& mesh) { return get(mesh.vertices) && get(mesh.tets); }
  bool done() const { return m_at == m_bytes.size(); }

 private:
  const std::string& m_bytes;
  std::size_t m_at = 0;
};

}  // namespace softgait::author::isolated
