#include "softgait/json_reader.h"

#include <cmath>

#include "softgait/file_io.h"

namespace softgait::json {

Json parse(const std::string& text, const std::string& file) {
  try {
    return Json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // Turn the byte offset into line:column.
    size_t offset = std::min(e.byte, text.size());
    long line = 1, column = 1;
    for (size_t i = 0; i + 1 < offset; ++i) {
      if (text[i] == '\n') { ++line; column = 1; } else { ++column; }
    }
    std::string what = e.what();
    size_t cut = what.find("parse error");
    if (cut != std::string::npos) what = what.substr(cut);
    throw Error(file, line, "column " + std::to_string(column) + ": invalid JSON (" + what + ")");
  } catch (const nlohmann::json::exception& e) {
    // A number too large for a double (1e999) is out_of_range.406, not a parse_error, and has no offset.
    std::string what = e.what();
    const size_t cut = what.find("] ");
    if (cut != std::string::npos) what = what.substr(cut + 2);
    throw Error(file, 0, "invalid JSON (" + what + ", expected numbers that fit a double)");
  }
}

Json read(const std::string& path, long long max_bytes) { return parse(read_file(path, max_bytes), path); }

std::string dump(const Json& value) { return value.dump(2) + "\n"; }

std::string item(const std::string& path, size_t index) { return path + "[" + std::to_string(index) + "]"; }

Vec3 to_vec3(const Json& value, const std::string& file, const std::string& where) {
  if (!value.is_array() || value.size() != 3) throw Error(file, 0, where + ": expected an array of 3 numbers");
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    if (!value[static_cast<size_t>(i)].is_number()) throw Error(file, 0, where + ": expected an array of 3 numbers");
    out[i] = value[static_cast<size_t>(i)].get<double>();
    if (!std::isfinite(out[i])) throw Error(file, 0, where + ": expected finite numbers");
  }
  return out;
}

Object::Object(const Json& value, std::string file, std::string path)
    : m_value(value), m_file(std::move(file)), m_path(std::move(path)) {
  if (!m_value.is_object()) throw Error(m_file, 0, (m_path.empty() ? "top level" : m_path) + ": expected an object");
}

std::string Object::where(const std::string& key) const { return m_path.empty() ? key : m_path + "." + key; }

void Object::fail(const std::string& key, const std::string& message) const {
  throw Error(m_file, 0, where(key) + ": " + message);
}

bool Object::has(const std::string& key) const { return m_value.contains(key); }

const Json& Object::at(const std::string& key) {
  if (!m_value.contains(key)) fail(key, "missing");
  m_read.insert(key);
  return m_value.at(key);
}

Object Object::object(const std::string& key) { return Object(at(key), m_file, where(key)); }

double Object::number(const std::string& key) {
  const Json& v = at(key);
  if (!v.is_number()) fail(key, "expected a number");
  double d = v.get<double>();
  if (!std::isfinite(d)) fail(key, "expected a finite number");
  return d;
}
double Object::number(const std::string& key, double fallback) { return has(key) ? number(key) : fallback; }

double Object::number_in(const std::string& key, double lo, double hi) {
  double d = number(key);
  if (d < lo || d > hi)
    fail(key, "expected a number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], found " +
                  std::to_string(d));
  return d;
}
double Object::number_in(const std::string& key, double lo, double hi, double fallback) {
  return has(key) ? number_in(key, lo, hi) : fallback;
}

long long Object::integer(const std::string& key, long long lo, long long hi) {
  const Json& v = at(key);
  if (!v.is_number_integer()) fail(key, "expected an integer");
  long long i = v.is_number_unsigned() && v.get<unsigned long long>() > static_cast<unsigned long long>(hi)
                    ? hi + 1
                    : v.get<long long>();
  if (i < lo || i > hi)
    fail(key, "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], found " + v.dump());
  return i;
}
long long Object::integer(const std::string& key, long long lo, long long hi, long long fallback) {
  return has(key) ? integer(key, lo, hi) : fallback;
}

std::string Object::string(const std::string& key) {
  const Json& v = at(key);
  if (!v.is_string()) fail(key, "expected a string");
  return v.get<std::string>();
}
std::string Object::string(const std::string& key, const std::string& fallback) {
  return has(key) ? string(key) : fallback;
}

bool Object::boolean(const std::string& key, bool fallback) {
  if (!has(key)) return fallback;
  const Json& v = at(key);
  if (!v.is_boolean()) fail(key, "expected true or false");
  return v.get<bool>();
}

Vec3 Object::vec3(const std::string& key) { return to_vec3(at(key), m_file, where(key)); }

void Object::finish() const {
  for (const auto& [key, value] : m_value.items()) {
    (void)value;
    if (!m_read.count(key)) throw Error(m_file, 0, where(key) + ": unknown key");
  }
}

}  // namespace softgait::json
