# The bad-input corpus (tests/data/bad/cases.txt) through the real command lines, one CTest case per
# line. Bundle inputs are corrupted copies of the quadruped fixture bundle (tests/evolver).
if(TARGET softgait-author AND TARGET softgait-evolve)
  add_executable(test_bad_inputs test_bad_inputs.cpp)
  target_link_libraries(test_bad_inputs PRIVATE softgait::bundle nlohmann_json::nlohmann_json softgait_warnings
                                                GTest::gtest GTest::gtest_main)
  add_dependencies(test_bad_inputs softgait-author softgait-evolve)
  # The cases are discovered from cases.txt after each link: an edited corpus relinks the test.
  set_source_files_properties(test_bad_inputs.cpp PROPERTIES OBJECT_DEPENDS ${PROJECT_SOURCE_DIR}/tests/data/bad/cases.txt)
  target_compile_definitions(test_bad_inputs PRIVATE
    SOFTGAIT_BAD_DIR="${PROJECT_SOURCE_DIR}/tests/data/bad"
    SOFTGAIT_TINY_EXPERIMENT="${CMAKE_CURRENT_SOURCE_DIR}/tiny_experiment.json"
    SOFTGAIT_AUTHOR_EXE="$<TARGET_FILE:softgait-author>" SOFTGAIT_EVOLVE_EXE="$<TARGET_FILE:softgait-evolve>")
  gtest_discover_tests(test_bad_inputs DISCOVERY_TIMEOUT 60 PROPERTIES FIXTURES_REQUIRED quadruped_bundle
                       ENVIRONMENT SOFTGAIT_QUADRUPED_BUNDLE=${CMAKE_BINARY_DIR}/quadruped.bundle)
endif()
