// parse_manifest (bundle.json) on arbitrary bytes; an accepted manifest must round-trip.
#include "fuzz_common.h"
#include "softgait/bundle.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  softgait::fuzz::run(data, size, [](const std::string& text) {
    const softgait::Manifest m = softgait::parse_manifest(text, "bundle.json");
    const std::string once = softgait::format_manifest(m);
    softgait::fuzz::round_trip(
        once,
        [](const std::string& t) { return softgait::format_manifest(softgait::parse_manifest(t, "bundle.json")); },
        "bundle.json");
    (void)softgait::bundle_hash(m);
  });
  return 0;
}
