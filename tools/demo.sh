#!/usr/bin/env bash
# The main job on the shipped robot: set up and build; author its bundle (five densities, muscles,
# previews); evolve briefly (assets/quadruped/demo.json: a few minutes on 2 cores); then plot the
# fitness, replay the best gait as a video and a filmstrip, and write an HTML report.
#   tools/demo.sh [OUT]     (default: out)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
out=${1:-out}
"$here/tools/setup.sh" "$here/build"
author="$here/build/tools/softgait-author"
evolve="$here/build/evolver/softgait-evolve"
mkdir -p "$out"
rm -rf "$out/run"   # the demo starts its run afresh (a real run continues with `resume`)

echo "== authoring the shipped quadruped into $out/quadruped.bundle"
"$author" build "$here/assets/quadruped/quadruped.spec.json" -o "$out/quadruped.bundle"
"$author" info "$out/quadruped.bundle" --json > "$out/bundle-info.json"
cp "$out/quadruped.bundle/previews/contact-sheet-iso.png" "$out/densities.png"

echo "== evolving briefly into $out/run"
"$evolve" run "$out/quadruped.bundle" --config "$here/assets/quadruped/demo.json" -o "$out/run"

echo "== plot, replay of the best gait, report"
"$evolve" plot "$out/run" -o "$out/fitness.png"
"$evolve" replay "$out/run" --fps 20 --width 800 --height 450 -o "$out/replay"
cp "$out/run/best.json" "$out/best-gait.json"
"$evolve" report "$out/run" --replay "$out/replay" -o "$out/report.html"
echo "== done: $out/ holds densities.png, fitness.png, best-gait.json, replay/ (replay.mp4, filmstrip.png), report.html"
