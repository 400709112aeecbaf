# Debian 12 packages (tools/setup.sh installs them). Each is wrapped in one imported target of ours
# and linked PRIVATE by the one library that uses it.
find_package(PkgConfig REQUIRED)

function(softgait_require found package what)
  if(NOT ${found})
    message(FATAL_ERROR "softgait needs ${what} (Debian package ${package}); run tools/setup.sh")
  endif()
endfunction()

find_package(assimp CONFIG QUIET)
softgait_require(assimp_FOUND libassimp-dev "assimp")

find_package(CGAL CONFIG QUIET)
softgait_require(CGAL_FOUND libcgal-dev "CGAL")

find_package(embree 3 CONFIG QUIET)
softgait_require(embree_FOUND libembree-dev "Embree 3")

pkg_check_modules(BULLET QUIET IMPORTED_TARGET bullet-float64)
softgait_require(BULLET_FOUND "libbullet-dev libbullet-extras-dev" "Bullet built in double precision (pkg-config bullet-float64)")

find_package(Eigen3 CONFIG QUIET)
softgait_require(Eigen3_FOUND libeigen3-dev "Eigen 3")

pkg_check_modules(OSMESA QUIET IMPORTED_TARGET osmesa)
softgait_require(OSMESA_FOUND libosmesa6-dev "OSMesa")

# CHOLMOD (SuiteSparse): the supernodal Cholesky factorisation of the author's calibration.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
find_library(CHOLMOD_LIBRARY cholmod)
softgait_require(CHOLMOD_LIBRARY libsuitesparse-dev "CHOLMOD (SuiteSparse)")
softgait_require(CHOLMOD_INCLUDE_DIR libsuitesparse-dev "CHOLMOD's headers (SuiteSparse)")
# The BLAS and LAPACK CHOLMOD's supernodal kernels call: ATLAS's, linked by path (and found at run
# time through the run path), not whichever libblas.so.3 Debian's alternatives select, so that a
# bundle's bits do not depend on the BLAS a machine has installed. ATLAS's Debian build has no
# run-time choice of kernels (OpenBLAS and BLIS choose by the CPU), and its kernels take about a
# third off the reference BLAS's time (docs/performance.md, Authoring the shipped robot).
find_library(SOFTGAIT_BLAS_LIBRARY NAMES libblas.so.3 PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/atlas NO_DEFAULT_PATH)
find_library(SOFTGAIT_LAPACK_LIBRARY NAMES liblapack.so.3 PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/atlas NO_DEFAULT_PATH)
softgait_require(SOFTGAIT_BLAS_LIBRARY libatlas3-base "ATLAS's BLAS")
softgait_require(SOFTGAIT_LAPACK_LIBRARY libatlas3-base "ATLAS's LAPACK")
# Linked even though no object of ours calls them (Debian's linker drops such libraries by
# default), so that the executable loads them before CHOLMOD asks for a libblas.so.3.
set(SOFTGAIT_BLAS_LINK "-Wl,--push-state,--no-as-needed" ${SOFTGAIT_LAPACK_LIBRARY} ${SOFTGAIT_BLAS_LIBRARY}
                      "-Wl,--pop-state")

find_package(nlohmann_json CONFIG QUIET)
softgait_require(nlohmann_json_FOUND nlohmann-json3-dev "nlohmann JSON")

find_package(CLI11 CONFIG QUIET)
softgait_require(CLI11_FOUND libcli11-dev "CLI11")

find_path(STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb)
softgait_require(STB_INCLUDE_DIR libstb-dev "stb (stb_image_write.h)")
add_library(softgait_stb INTERFACE)
target_include_directories(softgait_stb SYSTEM INTERFACE ${STB_INCLUDE_DIR})

find_package(MPI QUIET COMPONENTS CXX)
softgait_require(MPI_CXX_FOUND "libopenmpi-dev openmpi-bin" "MPI (OpenMPI)")

find_package(Threads REQUIRED)

if(SOFTGAIT_BUILD_PYTHON)
  # Debian's interpreter, not whichever python3 comes first on PATH (pyenv, a venv): the Debian
  # packages the module and its tests use (python3-numpy, python3-pandas, python3-pytest) are its.
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the softgait module is built for")
  endif()
  find_package(Python 3 QUIET COMPONENTS Interpreter Development.Module)
  softgait_require(Python_Development.Module_FOUND python3-dev "Python 3 headers")
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 CONFIG QUIET)
  softgait_require(pybind11_FOUND "pybind11-dev python3-pybind11" "pybind11")
endif()

if(SOFTGAIT_BUILD_TESTS)
  find_package(GTest CONFIG QUIET)
  softgait_require(GTest_FOUND libgtest-dev "GoogleTest")
endif()
