// parse_genome on arbitrary bytes, with and without expected muscle names; accepted genomes must
// round-trip through format_genome.
#include "fuzz_common.h"
#include "softgait/evolve/genome.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace softgait::evolve;
  static const std::vector<std::string> kExpected = {"hip_l", "hip_r"};
  for (const auto* expected : {static_cast<const std::vector<std::string>*>(nullptr), &kExpected}) {
    softgait::fuzz::run(data, size, [&](const std::string& text) {
      const Genome g = expected ? parse_genome(text, "fuzz.genome.json", *expected) : parse_genome(text, "fuzz.genome.json");
      const std::string once = format_genome(g);
      softgait::fuzz::round_trip(
          once, [](const std::string& t) { return format_genome(parse_genome(t, "fuzz.genome.json")); }, "genome");
    });
  }
  return 0;
}
