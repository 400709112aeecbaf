#pragma once
/// Which softgait this is: the project's version and the commit it was built from.

namespace softgait {

/// The project version (CMakeLists.txt), e.g. "0.1.0".
inline constexpr const char* kVersion = SOFTGAIT_VERSION;

/// The commit this build was made from, 7 hex digits, or "unknown" when built outside a git
/// checkout (cmake/commit.cmake).
const char* build_commit();

}  // namespace softgait
