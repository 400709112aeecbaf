#pragma once
// Shared by the libFuzzer harnesses (docs/reliability.md). A reader may reject its input only by
// throwing softgait::Error with a one-line printable message; any other exception, a multi-line message, a
// crash, a leak or undefined behaviour is a finding.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "softgait/error.h"

namespace softgait::fuzz {

[[noreturn]] inline void finding(const char* what, const std::string& detail) {
  std::fprintf(stderr, "FUZZ FINDING: %s: %s\n", what, detail.c_str());
  std::abort();
}

/// Run `body(text)`; abort on anything but success or a one-line softgait::Error.
template <class Body>
void run(const uint8_t* data, size_t size, Body&& body) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    body(text);
  } catch (const Error& e) {
    const std::string what = e.what();
    bool printable = !what.empty();
    for (const char c : what) printable = printable && (static_cast<unsigned char>(c) >= 0x20 && c != 0x7f);
    if (!printable) finding("Error message is empty or has control characters (not one printable line)", what);
  } catch (const std::exception& e) {
    finding("exception other than softgait::Error (the CLI reports it as an internal error)", e.what());
  }
}

/// Abort when what a reader accepted, once formatted, does not read back (`reformat` parses the
/// formatted text and formats it again) or reads back different.
template <class Reformat>
void round_trip(const std::string& once, Reformat&& reformat, const char* what) {
  std::string twice;
  try {
    twice = reformat(once);
  } catch (const std::exception& e) {
    finding(what, std::string("accepted input, formatted, is rejected: ") + e.what() + "\n" + once);
  }
  if (once != twice) finding(what, "formatted text differs after a round trip:\n" + once + "\n---\n" + twice);
}

}  // namespace softgait::fuzz
