#pragma once
// Internal to softgait::evolve (not installed): the run folder's checkpoint file, its integrity
// check and the fall-back to checkpoint.prev.json. Format: docs/evolution.md, "Checkpoints". The
// files' names are RunFolder's (checkpoint_file, previous_checkpoint_file).
#include <string>

#include "softgait/evolve/coevolution.h"

namespace softgait::evolve {

/// Checkpoint text (version 2): one line of JSON, `{"format":"softgait-checkpoint","version":2,
/// "generation":G,"length":L,"fnv1a64":"<16 hex>","state":<L bytes>}` and a newline, where the
/// checksum is the FNV-1a 64 of the L state bytes.
std::string format_checkpoint(const EvolutionState& state, const std::string& bundle_hash);
/// Parse checkpoint text read from `file` (version 2, or version 1 without a checksum); throws
/// Error naming the file and what is damaged (truncation, checksum, element) or mismatched.
EvolutionState parse_checkpoint(const std::string& text, const std::string& file, const std::string& bundle_hash);

/// Write `dir`/checkpoint.json, keeping the one it replaces as checkpoint.prev.json. If the new one
/// cannot be written (full disk) both files stay as they were and Error says so.
void write_checkpoint(const std::string& dir, const EvolutionState& state, const std::string& bundle_hash);

/// What load_checkpoint found.
struct LoadedCheckpoint {
  bool found = true;     ///< false: neither file exists (the run stopped before its first checkpoint)
  EvolutionState state;  ///< when found
  std::string file;      ///< the file the state came from
  std::string warning;   ///< one line when the newest checkpoint was not used, else empty
};
/// checkpoint.json, or checkpoint.prev.json (with a warning) if it is missing or damaged; throws
/// one Error naming both files when a file exists but neither is readable.
LoadedCheckpoint load_checkpoint(const std::string& dir, const std::string& bundle_hash);

/// Delete what killed writers left in `dir`: `<file>.tmp-<pid>` of write_file_atomic and the
/// `*.new` files of write_checkpoint. Only one process works on a run folder at a time.
void remove_stale_temporaries(const std::string& dir);

}  // namespace softgait::evolve
