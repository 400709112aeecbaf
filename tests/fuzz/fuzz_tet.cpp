// parse_tet on arbitrary bytes; what it accepts must round-trip through format_tet.
#include "fuzz_common.h"
#include "softgait/formats.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  softgait::fuzz::run(data, size, [](const std::string& text) {
    const softgait::TetMesh mesh = softgait::parse_tet(text, "fuzz.tet");
    const std::string once = softgait::format_tet(mesh);
    softgait::fuzz::round_trip(
        once, [](const std::string& t) { return softgait::format_tet(softgait::parse_tet(t, "fuzz.tet")); }, ".tet");
  });
  return 0;
}
