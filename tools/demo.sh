#!/usr/bin/env bash
# The main job on the shipped robot: set up and build, then author its bundle (five densities,
# muscles, previews) into an output folder.
#   tools/demo.sh [OUT]     (default: out)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${1:-out}
"$here/tools/setup.sh" "$here/build"
bin="$here/build"
mkdir -p "$out"

echo "== authoring the shipped quadruped into $out/quadruped.bundle"
"$bin/tools/softgait-author" build "$here/assets/quadruped/quadruped.spec.json" -o "$out/quadruped.bundle"
"$bin/tools/softgait-author" info "$out/quadruped.bundle" --json > "$out/bundle-info.json"
echo "== done: $out/quadruped.bundle (previews in $out/quadruped.bundle/previews/)"
