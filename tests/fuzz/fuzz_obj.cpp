// parse_obj (the bundle's surface reader) on arbitrary bytes; accepted input must round-trip.
#include "fuzz_common.h"
#include "softgait/formats.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  softgait::fuzz::run(data, size, [](const std::string& text) {
    const softgait::SurfaceMesh mesh = softgait::parse_obj(text, "fuzz.obj");
    const std::string once = softgait::format_obj(mesh);
    softgait::fuzz::round_trip(
        once, [](const std::string& t) { return softgait::format_obj(softgait::parse_obj(t, "fuzz.obj")); }, ".obj");
  });
  return 0;
}
