#pragma once
/// JSON forms of bundle types, for the manifest and for reports that repeat its entries (internal
/// target softgait::json, like json_reader.h).
#include "softgait/bundle.h"
#include "softgait/json_reader.h"

namespace softgait::json {

/// The manifest's "muscle_calibration" object.
Json calibration_json(const MuscleCalibration& calibration);
/// bundle.json's "model_repair" object (mode, actions, hausdorff_ratio, volume_change or null).
Json repair_json(const ModelRepair& repair);

}  // namespace softgait::json
