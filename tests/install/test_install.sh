#!/usr/bin/env bash
# test_install.sh BUILD_DIR CONSUMER_SOURCE BUNDLE [PYTHON]
# Installs BUILD_DIR into a temporary prefix, builds the consumer against it, and checks that it and
# the installed softgait-evolve (and, given PYTHON, the installed Python package) agree bit for bit.
set -euo pipefail
build=$1 consumer=$2 bundle=$3 python=${4:-}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "test_install: $*" >&2; exit 1; }

cmake --install "$build" --prefix "$tmp/prefix" > "$tmp/install.log" || { cat "$tmp/install.log"; fail "cmake --install failed"; }
for f in bin/softgait-evolve bin/softgait-author include/softgait/bundle.h include/softgait/evolve/simulate.h \
         lib/cmake/softgait/softgaitConfig.cmake; do
  [ -e "$tmp/prefix/$f" ] || fail "$f is not installed"
done
cmake -S "$consumer" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_BUILD_TYPE=Release > "$tmp/configure.log" 2>&1 ||
  { cat "$tmp/configure.log"; fail "the consumer does not configure against the install"; }
cmake --build "$tmp/consumer" > "$tmp/build.log" 2>&1 || { cat "$tmp/build.log"; fail "the consumer does not build"; }

read -r status ours < <("$tmp/consumer/walk" "$bundle" 3 medlow 400)
cli=$("$tmp/prefix/bin/softgait-evolve" eval "$bundle" --seed 3 --density medlow --steps 400 --json)
distance=$(echo "$cli" | sed -E 's/.*"distance":([^,]+),.*/\1/')
# Both decimals read back as the same double (awk converts them with strtod).
[ "$status" = ok ] && awk -v a="$ours" -v b="$distance" 'BEGIN { exit !(a + 0 == b + 0) }' ||
  fail "the consumer printed '$status $ours', softgait-evolve eval says distance $distance"
! "$tmp/consumer/walk" "$tmp/missing" 1 low 10 2> "$tmp/err" || fail "walk accepted a missing bundle"
grep -q "^walk: .*missing" "$tmp/err" || fail "walk's error does not name the bundle: $(cat "$tmp/err")"

# The author's library is a component of its own.
mkdir -p "$tmp/author"
cat > "$tmp/author/CMakeLists.txt" <<'CMAKE'
cmake_minimum_required(VERSION 3.25)
project(author_consumer LANGUAGES CXX)
find_package(softgait REQUIRED COMPONENTS author)
if(NOT TARGET softgait::author OR NOT TARGET softgait::bundle)
  message(FATAL_ERROR "softgait::author or softgait::bundle missing")
endif()
CMAKE
cmake -S "$tmp/author" -B "$tmp/author/build" -DCMAKE_PREFIX_PATH="$tmp/prefix" > "$tmp/author.log" 2>&1 ||
  { cat "$tmp/author.log"; fail "find_package(softgait COMPONENTS author) fails"; }

if [ -n "$python" ]; then
  site=$(find "$tmp/prefix" -type d -name dist-packages | head -1)
  [ -n "$site" ] || fail "the Python package is not installed"
  PYTHONPATH=$site "$python" - "$bundle" "$distance" "$tmp/prefix" <<'PY' || fail "the installed Python package disagrees"
import sys
import softgait
bundle, distance, prefix = sys.argv[1], float(sys.argv[2]), sys.argv[3]
assert softgait.__file__.startswith(prefix), softgait.__file__
b = softgait.Bundle(bundle)
r = softgait.simulate(b, softgait.random_genome(b, 3, "medlow"), "medlow", steps=400)
assert r.distance == distance, (r.distance, distance)
PY
fi
echo "installed, consumer built, distance $distance agrees"
