// parse_checkpoint (evolver/run/checkpoint.h, internal to softgait::evolve) on arbitrary bytes; an
// accepted checkpoint must round-trip through format_checkpoint.
#include <nlohmann/json.hpp>

#include "checkpoint.h"
#include "fuzz_common.h"

namespace {

// The hash the text claims (so the fuzzer gets past the bundle check), else a fixed one.
std::string claimed_hash(const std::string& text) {
  const auto j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_object() && j.contains("bundle_hash") && j["bundle_hash"].is_string())
    return j["bundle_hash"].get<std::string>();
  return "0123456789abcdef";
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace softgait::evolve;
  softgait::fuzz::run(data, size, [](const std::string& text) {
    const std::string hash = claimed_hash(text);
    const EvolutionState s = parse_checkpoint(text, "checkpoint.json", hash);
    const std::string once = format_checkpoint(s, hash);
    softgait::fuzz::round_trip(
        once,
        [&](const std::string& t) { return format_checkpoint(parse_checkpoint(t, "checkpoint.json", hash), hash); },
        "checkpoint");
  });
  return 0;
}
