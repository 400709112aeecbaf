# softgait::render: headless OSMesa rendering of scenes to images, PNG output, contact sheets.
add_library(softgait_render STATIC
  src/image.cpp
  src/scene.cpp
  src/renderer.cpp
)
add_library(softgait::render ALIAS softgait_render)
target_include_directories(softgait_render PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# Public headers use only softgait/geometry.h and softgait/error.h (header-only parts of the bundle
# library); OSMesa and stb stay private.
target_link_libraries(softgait_render
  PUBLIC softgait::bundle
  PRIVATE softgait_warnings PkgConfig::OSMESA softgait_stb)
