#pragma once
/// Which softgait this is: the project's version and the commit it was built from.

#include <string>

namespace softgait {

/// The project version (CMakeLists.txt), e.g. "0.1.0".
inline constexpr const char* kVersion = SOFTGAIT_VERSION;

/// The commit this build was made from, 7 hex digits, or "unknown" when built outside a git
/// checkout (cmake/commit.cmake).
const char* build_commit();
/// CMAKE_BUILD_TYPE of this build ("Release", "Debug", ...; "unspecified" when none was set).
const char* build_type();
/// "PROGRAM VERSION (commit C, BUILD_TYPE build)": the first line of a program's --version.
inline std::string version_line(const std::string& program) {
  return program + " " + kVersion + " (commit " + build_commit() + ", " + build_type() + " build)";
}

}  // namespace softgait
