#pragma once
/// Strict JSON reading for softgait's own files (bundle manifest, specs, configs, genomes): errors
/// name the file and the element (`spec.json: muscles[3].a: expected an array of 3 numbers`),
/// unknown keys are errors. Internal target softgait::json; not part of any public API.
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "softgait/error.h"
#include "softgait/geometry.h"

namespace softgait::json {

using Json = nlohmann::ordered_json;

/// Parse JSON text; a syntax error names the file, line and column.
Json parse(const std::string& text, const std::string& file);
/// Read and parse a JSON file (size capped).
Json read(const std::string& path, long long max_bytes = 16LL << 20);
/// Pretty JSON text with a trailing newline.
std::string dump(const Json& value);

/// A view of one JSON object that tracks which keys were read, so finish() can reject the rest.
class Object {
 public:
  Object(const Json& value, std::string file, std::string path);
  bool has(const std::string& key) const;
  const Json& at(const std::string& key);  ///< required member
  Object object(const std::string& key);   ///< required member that is an object
  double number(const std::string& key);
  double number(const std::string& key, double fallback);
  /// A number in [lo, hi].
  double number_in(const std::string& key, double lo, double hi);
  double number_in(const std::string& key, double lo, double hi, double fallback);
  long long integer(const std::string& key, long long lo, long long hi);
  long long integer(const std::string& key, long long lo, long long hi, long long fallback);
  std::string string(const std::string& key);
  std::string string(const std::string& key, const std::string& fallback);
  bool boolean(const std::string& key, bool fallback);
  Vec3 vec3(const std::string& key);
  /// Throw naming the first key that was never read.
  void finish() const;

  [[noreturn]] void fail(const std::string& key, const std::string& message) const;
  std::string where(const std::string& key) const;
  const std::string& file() const { return m_file; }
  const Json& value() const { return m_value; }

 private:
  const Json& m_value;
  std::string m_file, m_path;
  std::set<std::string> m_read;
};

/// Element name for error messages: `path[index]`.
std::string item(const std::string& path, size_t index);
/// A JSON array of 3 finite numbers as Vec3; `where` names it in errors.
Vec3 to_vec3(const Json& value, const std::string& file, const std::string& where);

}  // namespace softgait::json
