# softgait::author: the authoring tool's library (import, tetrahedralize, muscles, mirror).
# Other parts append their sources with target_sources(softgait_author PRIVATE ...).
add_library(softgait_author STATIC
  author/src/import.cpp
  author/src/isolated.cpp
  author/src/import_guards.cpp
  author/src/import_surface.cpp
  author/src/tetrahedralize_cgal.cpp
  author/src/shape_cgal.cpp
  author/src/mirror_cgal.cpp
  author/src/mirror.cpp
  author/src/repair_cgal.cpp
)
add_library(softgait::author ALIAS softgait_author)
target_include_directories(softgait_author PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/author/include>)
target_link_libraries(softgait_author
  PUBLIC softgait::bundle
  PRIVATE softgait_warnings assimp::assimp CGAL::CGAL)

# CGAL (its only users are tetrahedralize_cgal.cpp, shape_cgal.cpp and mirror_cgal.cpp) dominates compile time and
# debug-info size. g++ 12 reports a -Wmaybe-uninitialized inside Boost.Graph (used by CGAL's feature
# detection) and a -Warray-bounds inside CGAL's tetrahedral remeshing (createMLSSurfaces) at -O2.
set_source_files_properties(author/src/tetrahedralize_cgal.cpp
                            PROPERTIES COMPILE_OPTIONS "-g0;-Wno-maybe-uninitialized;-Wno-array-bounds")
set_source_files_properties(author/src/shape_cgal.cpp author/src/mirror_cgal.cpp author/src/repair_cgal.cpp
                            PROPERTIES COMPILE_OPTIONS "-g0;-Wno-maybe-uninitialized")

# Muscles (Embree ray casts for the mirror), the spec, previews (softgait::render) and the commands.
target_sources(softgait_author PRIVATE
  author/src/spec.cpp
  author/src/muscles.cpp
  author/src/previews.cpp
  author/src/pipeline.cpp
  author/src/calibration.cpp
)
target_link_libraries(softgait_author PRIVATE embree softgait::json softgait::render Eigen3::Eigen Threads::Threads
                                              ${CHOLMOD_LIBRARY} ${SOFTGAIT_BLAS_LINK})
target_include_directories(softgait_author SYSTEM PRIVATE ${CHOLMOD_INCLUDE_DIR})

add_executable(softgait-author cli/main.cpp)
target_link_libraries(softgait-author PRIVATE softgait::author softgait_warnings CLI11::CLI11)
# Installed, it keeps the run path to ATLAS's BLAS (cmake/dependencies.cmake).
set_target_properties(softgait-author PROPERTIES INSTALL_RPATH_USE_LINK_PATH TRUE)
