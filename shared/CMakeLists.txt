# softgait::bundle: the bundle format and geometry types (no heavy dependencies).
add_library(softgait_bundle STATIC
  src/geometry.cpp
  src/file_io.cpp
  src/formats.cpp
  src/muscle.cpp
  src/bundle.cpp
  src/parallel.cpp
  ${PROJECT_BINARY_DIR}/generated/build_commit.cpp
  json/json_reader.cpp
)
add_library(softgait::bundle ALIAS softgait_bundle)
target_include_directories(softgait_bundle PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                           PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/json/include)
target_link_libraries(softgait_bundle PRIVATE softgait_warnings nlohmann_json::nlohmann_json PUBLIC Threads::Threads)
target_compile_definitions(softgait_bundle PUBLIC SOFTGAIT_VERSION="${PROJECT_VERSION}")

# softgait::json: strict JSON reading with file/element errors, for our own file formats (specs,
# configs, genomes). Internal: its header includes nlohmann, so it stays out of public headers.
add_library(softgait_json INTERFACE)
add_library(softgait::json ALIAS softgait_json)
target_include_directories(softgait_json INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/json/include>)
target_link_libraries(softgait_json INTERFACE softgait_bundle nlohmann_json::nlohmann_json)

add_subdirectory(render)
