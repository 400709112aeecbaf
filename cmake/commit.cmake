# The commit softgait is built from (git rev-parse --short=7 HEAD; "unknown" outside a git checkout),
# which run folders record. CMake configures again when HEAD or its branch moves, so the value
# follows new commits; only the generated source holding it is compiled again.
set(SOFTGAIT_COMMIT "unknown")
find_package(Git QUIET)
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short=7 HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE commit OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE failed)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --absolute-git-dir WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE git_dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(NOT failed AND commit MATCHES "^[0-9a-f]+$")
    set(SOFTGAIT_COMMIT ${commit})
    execute_process(COMMAND ${GIT_EXECUTABLE} symbolic-ref -q HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                    OUTPUT_VARIABLE branch OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    foreach(file HEAD ${branch} packed-refs)
      if(EXISTS ${git_dir}/${file})
        set_property(DIRECTORY ${PROJECT_SOURCE_DIR} APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${git_dir}/${file})
      endif()
    endforeach()
  endif()
endif()
set(SOFTGAIT_BUILD_TYPE "${CMAKE_BUILD_TYPE}")
if(NOT SOFTGAIT_BUILD_TYPE)
  set(SOFTGAIT_BUILD_TYPE unspecified)
endif()
configure_file(${PROJECT_SOURCE_DIR}/shared/src/build_commit.cpp.in ${PROJECT_BINARY_DIR}/generated/build_commit.cpp @ONLY)
