#!/usr/bin/env bash
# Install softgait's Debian packages and build it. Idempotent: safe to run again; a second run only
# refreshes the package lists and rebuilds what changed. Used by tools/demo.sh and tools/test.sh.
#   tools/setup.sh [BUILD_DIR]     (default: build)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:-$here/build}

packages=(
  g++ cmake ninja-build pkg-config
  libassimp-dev libcgal-dev libembree-dev libbullet-dev libbullet-extras-dev libeigen3-dev
  libosmesa6-dev libgtest-dev nlohmann-json3-dev libcli11-dev libstb-dev
  libsuitesparse-dev   # CHOLMOD: the calibration's factorisations
  libatlas3-base       # the BLAS CHOLMOD calls there (cmake/dependencies.cmake)
  libopenmpi-dev openmpi-bin ffmpeg
  gnuplot-nox chromium   # fitness plots; the HTML report's browser test
  # The Python module and its tests, for Debian's /usr/bin/python3 (docs/python.md)
  python3-dev pybind11-dev python3-pybind11 python3-numpy python3-pytest python3-pandas
  python3-matplotlib python3-cmaes python3-optuna   # examples/
  python3-meshio   # the test that reads replay --vtk and export --format vtk as ParaView would
)

sudo=()
if [ "$(id -u)" != 0 ]; then
  command -v sudo >/dev/null || { echo "setup.sh: run as root (or install sudo) to install packages" >&2; exit 1; }
  sudo=(sudo)
fi
echo "== installing Debian packages (${#packages[@]})"
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -qq
"${sudo[@]}" apt-get install -y -qq --no-install-recommends "${packages[@]}" >/dev/null

echo "== configuring and building in $build"
cmake -S "$here" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)"
