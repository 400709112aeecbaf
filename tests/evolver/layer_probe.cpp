// The layer check (Layers.* tests): compiled against one layer of the evolver with PROBE_HEADER, a
// header of the layer above it, this must fail with "No such file or directory", because a layer
// sees only its own headers and those of the layers below (evolver/CMakeLists.txt).
#include PROBE_HEADER
