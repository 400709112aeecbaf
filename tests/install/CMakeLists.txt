# `cmake --install` into a temporary prefix, then examples/cpp built against it with
# find_package(softgait), and the installed Python package imported from it.
if(SOFTGAIT_BUILD_EVOLVER AND SOFTGAIT_BUILD_AUTHOR)  # the bundle fixture is the author's
  add_test(NAME install.PackageBuildsAConsumerAndImportsInPython
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_install.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR}/examples/cpp
                   ${CMAKE_BINARY_DIR}/quadruped.bundle "$<$<BOOL:${SOFTGAIT_BUILD_PYTHON}>:${Python_EXECUTABLE}>")
  set_tests_properties(install.PackageBuildsAConsumerAndImportsInPython PROPERTIES FIXTURES_REQUIRED quadruped_bundle)
endif()
