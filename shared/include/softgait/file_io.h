#pragma once
/// Whole-file reading and crash-safe writing.
#include <cstdint>
#include <string>

namespace softgait {

/// Contents of a regular file; throws Error naming the path if it is missing, a directory,
/// unreadable or larger than `max_bytes`.
std::string read_file(const std::string& path, long long max_bytes = 512LL << 20);
/// Write `contents` to `path.tmp-<pid>`, fsync, and rename over `path`: readers see the old file or
/// the new one, never a part.
void write_file_atomic(const std::string& path, const std::string& contents);
/// 64-bit FNV-1a hash of bytes, as 16 lowercase hex digits (content hashes in manifests).
std::string content_hash(const std::string& bytes);

}  // namespace softgait
