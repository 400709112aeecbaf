# The Python module (docs/python.md): softgait._softgait, built into build/python/softgait beside a
# copy of the package's Python files, so `PYTHONPATH=build/python` imports it. It is built for the
# Python that Python_EXECUTABLE names (cmake/dependencies.cmake: Debian's /usr/bin/python3, whose
# packages numpy, pandas and pytest are).
set(SOFTGAIT_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)

pybind11_add_module(softgait_python MODULE NO_EXTRAS softgait_module.cpp)
set_target_properties(softgait_python PROPERTIES OUTPUT_NAME _softgait
                      LIBRARY_OUTPUT_DIRECTORY ${SOFTGAIT_PYTHON_DIR}/softgait)
target_link_libraries(softgait_python PRIVATE softgait_evolve_study softgait_warnings)

set(SOFTGAIT_PYTHON_FILES softgait/__init__.py)
foreach(file IN LISTS SOFTGAIT_PYTHON_FILES)
  configure_file(${file} ${SOFTGAIT_PYTHON_DIR}/${file} COPYONLY)
endforeach()

# The pytest suite (python/tests), one CTest test a file, on the shipped robot's bundle (which the
# author builds).
if(SOFTGAIT_BUILD_TESTS AND SOFTGAIT_BUILD_AUTHOR)
  file(GLOB SOFTGAIT_PYTHON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
  foreach(test IN LISTS SOFTGAIT_PYTHON_TESTS)
    get_filename_component(name ${test} NAME_WE)
    add_test(NAME python.${name}
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test}
             WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    set_tests_properties(python.${name} PROPERTIES FIXTURES_REQUIRED quadruped_bundle
      ENVIRONMENT "PYTHONPATH=${SOFTGAIT_PYTHON_DIR};SOFTGAIT_QUADRUPED_BUNDLE=${CMAKE_BINARY_DIR}/quadruped.bundle;SOFTGAIT_EVOLVE=$<TARGET_FILE:softgait-evolve>;SOFTGAIT_AUTHOR=$<TARGET_FILE:softgait-author>")
  endforeach()
endif()

# Installed where Debian's interpreter looks under the install prefix: /usr/local (the default) ->
# /usr/local/lib/python3.11/dist-packages, /usr -> /usr/lib/python3/dist-packages. Another prefix
# needs PREFIX/lib/python3.11/dist-packages on PYTHONPATH.
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(python_site lib/python3/dist-packages)
else()
  set(python_site lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages)
endif()
set(SOFTGAIT_PYTHON_INSTALL_DIR ${python_site} CACHE PATH "Where cmake --install puts the Python package softgait, under the prefix")
install(TARGETS softgait_python LIBRARY DESTINATION ${SOFTGAIT_PYTHON_INSTALL_DIR}/softgait)
install(FILES ${SOFTGAIT_PYTHON_FILES} DESTINATION ${SOFTGAIT_PYTHON_INSTALL_DIR}/softgait)
