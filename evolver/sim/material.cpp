#include "softgait/evolve/material.h"

#include <cmath>
#include <sstream>

#include "softgait/error.h"

namespace softgait::evolve {

void validate(const Material& m) {
  auto bad = [](const char* what, double v, const char* expected) {
    std::ostringstream s;
    s << "material: " << what << " = " << v << ", expected " << expected;
    throw Error(s.str());
  };
  if (!(m.shear_modulus > 0) || !std::isfinite(m.shear_modulus)) bad("shear_modulus", m.shear_modulus, "a positive number of Pa");
  if (!(m.poisson_ratio >= 0 && m.poisson_ratio < 0.49)) bad("poisson_ratio", m.poisson_ratio, "0 <= nu < 0.49");
  if (!(m.damping >= 0) || !std::isfinite(m.damping)) bad("damping", m.damping, "a non-negative number of s");
  if (!(m.friction >= 0) || !std::isfinite(m.friction)) bad("friction", m.friction, "a non-negative coefficient");
}

}  // namespace softgait::evolve
