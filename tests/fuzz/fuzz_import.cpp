// import_model (assimp behind our header guards and surface checks) on arbitrary bytes. The first
// byte picks the file extension, the rest is the file: import_model reads only from a path, so the
// bytes go to a file in a per-process temporary folder.
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "fuzz_common.h"
#include "softgait/author/import.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const char* kExtensions[] = {"obj", "off", "stl", "ply", "obj", "off", "stl", "ply"};
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("softgait-fuzz-import-" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  if (size < 1) return 0;
  const std::string path = (dir / (std::string("model.") + kExtensions[data[0] % 8])).string();
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
  }
  softgait::fuzz::run(data, size, [&](const std::string&) { (void)softgait::author::import_model(path); });
  return 0;
}
