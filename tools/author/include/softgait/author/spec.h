#pragma once
/// The authoring spec (JSON, see docs/authoring.md): which model, which densities, which muscles,
/// which previews.
#include <optional>
#include <string>
#include <vector>

#include "softgait/author/calibration.h"
#include "softgait/author/shape.h"
#include "softgait/author/tetrahedralize.h"
#include "softgait/geometry.h"

namespace softgait::author {

/// One end of a muscle: a position in model coordinates, or a vertex of a named density.
struct EndpointSpec {
  std::optional<Vec3> position;
  std::string density;  ///< with `vertex`: the density whose vertex is meant
  int vertex = -1;
};

struct MuscleSpecEntry {
  std::string name;
  EndpointSpec a, b;
  bool mirror = false;  ///< also place the mirror image across the symmetry plane
};

struct MuscleSpec {
  bool surface_only = true;                   ///< snap to surface vertices only
  CalibrationMethod calibration = CalibrationMethod::Nonlinear;  ///< strength calibration (calibration.h)
  Elasticity elasticity = kDefaultElasticity;  ///< the elastic formulation the calibration is for
  std::optional<double> match_strength;  ///< the nonlinear calibration's (none: default_match_strength)
  std::string mirror_from = "_l", mirror_to = "_r";  ///< name suffixes of a muscle and its mirror
  std::vector<MuscleSpecEntry> list;
};

struct PreviewSpec {
  int width = 800, height = 600;
  std::vector<std::string> views = {"iso", "side"};  ///< each of side, top, front, iso
};

struct AuthorSpec {
  std::string model;                 ///< model path, resolved against the spec's folder
  std::optional<Plane> symmetry;     ///< none: found from the model
  std::vector<DensitySpec> densities = default_densities();
  MuscleSpec muscles;
  PreviewSpec previews;
  ShapeTolerance shape_tolerance;    ///< how far each density may stray from the model's shape
};

/// Parse a spec; `file` names it in errors and its folder resolves `model`. Unknown keys, bad
/// values and duplicate names are errors naming the element (`spec.json: muscles.list[2].a: ...`).
AuthorSpec parse_author_spec(const std::string& text, const std::string& file);
AuthorSpec read_author_spec(const std::string& path);

/// True when `view` is one of side, top, front, iso.
bool is_preview_view(const std::string& view);

}  // namespace softgait::author
