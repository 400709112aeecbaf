#pragma once
/// A bundle: the folder the author writes and the evolver reads (see docs/formats.md).
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "softgait/elasticity.h"
#include "softgait/geometry.h"
#include "softgait/muscle.h"

namespace softgait {

constexpr int kBundleFormatVersion = 1;

/// How closely a density keeps the source model's shape (`bundle.json`'s per-density "shape",
/// measured by the author; absent in bundles written before commit 611a44c).
struct DensityShape {
  double volume_ratio = 0;     ///< tet-mesh volume / source surface volume
  double hausdorff_ratio = 0;  ///< two-sided Hausdorff distance between the density's surface and the
                               ///< source's, over the source's bounding-box diagonal
};

/// Manifest entry of one density.
struct DensityInfo {
  std::string name;       ///< [a-z0-9_-]+, unique in the bundle
  std::string obj_file, tet_file, muscles_file;
  long long vertex_count = 0, tet_count = 0, muscle_count = 0;
  std::string hash;       ///< content_hash of the three files' bytes, concatenated in that order
  std::optional<DensityShape> shape;
};

/// How the author set the muscles' strength scales (`bundle.json`'s "muscle_calibration"; absent
/// in bundles without muscles and in bundles written before commit 4873d2b).
struct MuscleCalibration {
  std::string method;           ///< "linear" or "nonlinear"
  std::string reference;        ///< the density whose scales are 1 (the one with the most vertices)
  std::string match;            ///< nonlinear: the density coarser ones were matched to; empty if none was
  double matched_strength = 0;  ///< with `match`: the muscle strength the match was made at
  /// The elastic formulation the scales were computed for ("elasticity"; absent, in bundles written
  /// before it was recorded: Tet, the only one calibrated then).
  Elasticity elasticity = Elasticity::Tet;
};

/// What the author did to a model that did not bound a volume (`bundle.json`'s "model_repair";
/// absent when the model was used as read).
struct ModelRepair {
  std::string mode;                  ///< "fix" or "wrap" (softgait-author --repair)
  std::vector<std::string> actions;  ///< one line per kind of change
  double hausdorff_ratio = 0;        ///< repaired vs read, two-sided, / bounding-box diagonal
  double volume_change = 0;          ///< repaired volume / read volume - 1; NaN (null) when the read one encloses none
};

/// `bundle.json`.
struct Manifest {
  int format_version = kBundleFormatVersion;
  std::string units = "m";
  std::string model_name;   ///< the source model's file name
  std::string source_hash;  ///< content_hash of the source model's bytes
  Plane symmetry{};         ///< left-right mirror plane of the model
  /// Every density is a half of the model meshed and mirrored across `symmetry`, so each is its own
  /// mirror image ("mesh_symmetry": "mirrored"; absent, "whole", in bundles before it existed).
  bool mirrored_mesh = false;
  std::vector<DensityInfo> densities;  ///< coarse to fine
  std::optional<MuscleCalibration> calibration;
  std::optional<ModelRepair> repair;
};

/// "mirrored" or "whole": Manifest::mirrored_mesh as bundle.json and the author's reports spell it.
inline const char* mesh_symmetry_name(bool mirrored) { return mirrored ? "mirrored" : "whole"; }

/// One density's meshes and muscles.
struct Density {
  std::string name;
  TetMesh tet;
  SurfaceMesh surface;   ///< boundary of `tet`, outward
  std::vector<Muscle> muscles;
  std::optional<DensityShape> shape;  ///< recorded in the manifest (DensityInfo::shape)
};

struct Bundle {
  Manifest manifest;
  std::string manifest_path;  ///< the bundle.json read_bundle read (errors name it); empty if built in memory
  std::vector<Density> densities;  ///< same order as manifest.densities
  /// The density called `name`; throws Error listing the available names.
  const Density& density(const std::string& name) const;
};

/// Parse `bundle.json` text; `file` names it in errors.
Manifest parse_manifest(const std::string& text, const std::string& file);
/// A density's name as bundles name their files: [a-z0-9_-]+, at most 32 characters.
bool is_valid_density_name(const std::string& name);

std::string format_manifest(const Manifest& manifest);

/// Read and validate a bundle folder: manifest, every file, counts and hashes.
Bundle read_bundle(const std::string& dir);
/// Write a bundle folder. The manifest's density entries (files, counts, hashes) are filled from
/// `densities`; the folder is built under a temporary name and renamed into place, replacing an
/// existing bundle only once the new one is complete. `extra` (optional) is called with the
/// temporary folder before the rename, to add files the manifest does not list (previews).
void write_bundle(const std::string& dir, const Manifest& manifest, const std::vector<Density>& densities,
                  const std::function<void(const std::string& tmp_dir)>& extra = {});

/// Hash identifying a whole bundle (of its manifest's density hashes and source hash).
std::string bundle_hash(const Manifest& manifest);

}  // namespace softgait
