include(GoogleTest)

# softgait_add_test(NAME SOURCES... LIBS...): one GoogleTest executable, registered with CTest.
function(softgait_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} softgait_warnings GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)  # test_util.h
  target_compile_definitions(${name} PRIVATE
    SOFTGAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SOFTGAIT_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/../data")
  set(props "")
  if(T_LABELS)
    set(props PROPERTIES LABELS "${T_LABELS}")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 ${props})
endfunction()

add_subdirectory(shared)
if(SOFTGAIT_BUILD_AUTHOR)
  add_subdirectory(tools)
endif()
if(SOFTGAIT_BUILD_EVOLVER)
  add_subdirectory(evolver)
endif()
add_subdirectory(bad_inputs)
add_subdirectory(install)

# --version names the version, the commit and the build type (and the evolver its physics).
if(SOFTGAIT_BUILD_EVOLVER)
  add_test(NAME Cli.EvolveVersion COMMAND softgait-evolve --version)
  set_tests_properties(Cli.EvolveVersion PROPERTIES PASS_REGULAR_EXPRESSION
    "^softgait-evolve ${PROJECT_VERSION} \\(commit ${SOFTGAIT_COMMIT}, ${SOFTGAIT_BUILD_TYPE} build\\)\nBullet [0-9]+\\.[0-9]+, double precision\n$")
endif()
if(SOFTGAIT_BUILD_AUTHOR)
  add_test(NAME Cli.AuthorVersion COMMAND softgait-author --version)
  set_tests_properties(Cli.AuthorVersion PROPERTIES PASS_REGULAR_EXPRESSION
    "^softgait-author ${PROJECT_VERSION} \\(commit ${SOFTGAIT_COMMIT}, ${SOFTGAIT_BUILD_TYPE} build\\)\n$")
endif()
