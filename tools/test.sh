#!/usr/bin/env bash
# Set up, build and run the whole test suite (what CI runs).
#   tools/test.sh
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$here/tools/setup.sh" "$here/build"
ctest --test-dir "$here/build" -j"$(nproc)" --output-on-failure --timeout 600
