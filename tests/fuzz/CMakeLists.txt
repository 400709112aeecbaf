# libFuzzer harnesses, one executable per reader a user can feed (docs/reliability.md). Built only
# with -DSOFTGAIT_FUZZ=ON and clang; cmake/sanitize.cmake instruments every target for coverage and
# with ASan+UBSan (SOFTGAIT_SANITIZE, address,undefined unless set).
function(softgait_add_fuzzer name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${F_LIBS} softgait_warnings)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

softgait_add_fuzzer(fuzz_tet LIBS softgait::bundle)
softgait_add_fuzzer(fuzz_obj LIBS softgait::bundle)
softgait_add_fuzzer(fuzz_muscles LIBS softgait::bundle)
softgait_add_fuzzer(fuzz_manifest LIBS softgait::bundle)
if(SOFTGAIT_BUILD_AUTHOR)
  softgait_add_fuzzer(fuzz_spec LIBS softgait::author)
  softgait_add_fuzzer(fuzz_import LIBS softgait::author)
endif()
if(SOFTGAIT_BUILD_EVOLVER)
  softgait_add_fuzzer(fuzz_experiment LIBS softgait::evolve)
  softgait_add_fuzzer(fuzz_genome LIBS softgait::evolve)
  softgait_add_fuzzer(fuzz_checkpoint LIBS softgait::evolve nlohmann_json::nlohmann_json)
  target_include_directories(fuzz_checkpoint PRIVATE ${PROJECT_SOURCE_DIR}/evolver/run)
endif()

# Every finding becomes an input under regressions/<harness>/: with SOFTGAIT_FUZZ on, CTest runs each
# harness once over its regression inputs (no fuzzing), so a fixed bug stays fixed.
enable_testing()
foreach(harness tet obj muscles manifest spec import experiment genome checkpoint)
  file(GLOB inputs ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${harness}/*)
  if(inputs AND TARGET fuzz_${harness})
    add_test(NAME fuzz_${harness}_regressions COMMAND fuzz_${harness} ${inputs})
    set_tests_properties(fuzz_${harness}_regressions PROPERTIES
                         ENVIRONMENT LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp)
  endif()
endforeach()
