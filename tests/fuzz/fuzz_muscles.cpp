// parse_muscles on arbitrary bytes, against a large and a small mesh; accepted input must round-trip.
#include "fuzz_common.h"
#include "softgait/formats.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  for (long long vertex_count : {1LL << 20, 8LL}) {
    softgait::fuzz::run(data, size, [&](const std::string& text) {
      const auto muscles = softgait::parse_muscles(text, "fuzz.muscles.txt", vertex_count);
      const std::string once = softgait::format_muscles(muscles);
      softgait::fuzz::round_trip(
          once,
          [&](const std::string& t) {
            return softgait::format_muscles(softgait::parse_muscles(t, "fuzz.muscles.txt", vertex_count));
          },
          ".muscles.txt");
    });
  }
  return 0;
}
