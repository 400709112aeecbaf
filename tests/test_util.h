#pragma once
// What every test suite uses: the message of the softgait::Error a call throws.
#include <functional>
#include <string>

#include "softgait/error.h"

namespace softgait {

/// The message of the Error `f` throws; "" when it throws none.
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace softgait
