// parse_experiment (experiment config JSON) on arbitrary bytes; accepted settings must round-trip.
#include "fuzz_common.h"
#include "softgait/evolve/experiment.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace softgait::evolve;
  softgait::fuzz::run(data, size, [](const std::string& text) {
    const ExperimentSettings s = parse_experiment(text, "fuzz.json");
    const std::string once = format_experiment(s);
    softgait::fuzz::round_trip(
        once, [](const std::string& t) { return format_experiment(parse_experiment(t, "fuzz.json")); }, "experiment");
  });
  return 0;
}
