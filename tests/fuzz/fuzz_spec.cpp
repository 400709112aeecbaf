// parse_author_spec (the author's JSON muscle spec) on arbitrary bytes.
#include "fuzz_common.h"
#include "softgait/author/spec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  softgait::fuzz::run(data, size, [](const std::string& text) {
    (void)softgait::author::parse_author_spec(text, "/nonexistent/fuzz/spec.json");
  });
  return 0;
}
