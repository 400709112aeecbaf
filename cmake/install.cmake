# `cmake --install`: the programs, the libraries and their public headers, a CMake package
# (find_package(softgait) gives softgait::bundle, softgait::render, softgait::evolve and its layers
# softgait::evolve_sim ... evolve_study; COMPONENTS author adds softgait::author; their Debian
# dependencies are found by softgaitConfig.cmake) and the Python module (python/CMakeLists.txt).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(SOFTGAIT_CMAKE_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/softgait)
# Libraries as find_package(softgait) names them (softgait::NAME); the internal ones (warnings,
# json, stb) are exported only because static libraries carry their private links.
set(exports softgait_bundle:bundle softgait_json:json softgait_warnings:warnings softgait_render:render
            softgait_stb:stb)
set(headers ${PROJECT_SOURCE_DIR}/shared/include/ ${PROJECT_SOURCE_DIR}/shared/render/include/)
if(SOFTGAIT_BUILD_AUTHOR)
  list(APPEND headers ${PROJECT_SOURCE_DIR}/tools/author/include/)
  install(TARGETS softgait-author RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
if(SOFTGAIT_BUILD_EVOLVER)
  foreach(layer IN LISTS SOFTGAIT_EVOLVE_LAYERS)
    list(APPEND exports softgait_evolve_${layer}:evolve_${layer})
    list(APPEND headers ${PROJECT_SOURCE_DIR}/evolver/${layer}/include/)
  endforeach()
  list(APPEND exports softgait_evolve:evolve)
  install(TARGETS softgait-evolve RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

set(targets)
foreach(entry IN LISTS exports)
  string(REPLACE ":" ";" pair ${entry})
  list(GET pair 0 target)
  list(GET pair 1 name)
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  list(APPEND targets ${target})
endforeach()
install(TARGETS ${targets} EXPORT softgait ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT softgait NAMESPACE softgait:: FILE softgaitTargets.cmake DESTINATION ${SOFTGAIT_CMAKE_INSTALL_DIR})
if(SOFTGAIT_BUILD_AUTHOR)  # its own export, loaded by find_package(softgait COMPONENTS author)
  set_target_properties(softgait_author PROPERTIES EXPORT_NAME author)
  install(TARGETS softgait_author EXPORT softgait_author ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT softgait_author NAMESPACE softgait:: FILE softgaitAuthorTargets.cmake
          DESTINATION ${SOFTGAIT_CMAKE_INSTALL_DIR})
endif()

set(SOFTGAIT_PACKAGE_AUTHOR ${SOFTGAIT_BUILD_AUTHOR})
set(SOFTGAIT_PACKAGE_EVOLVER ${SOFTGAIT_BUILD_EVOLVER})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/softgaitConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/softgaitConfig.cmake INSTALL_DESTINATION ${SOFTGAIT_CMAKE_INSTALL_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/softgaitConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/softgaitConfig.cmake ${PROJECT_BINARY_DIR}/softgaitConfigVersion.cmake
        DESTINATION ${SOFTGAIT_CMAKE_INSTALL_DIR})

install(FILES ${PROJECT_SOURCE_DIR}/LICENSES/GPL-3.0-or-later.txt ${PROJECT_SOURCE_DIR}/CITATION.cff
        DESTINATION ${CMAKE_INSTALL_DOCDIR})
