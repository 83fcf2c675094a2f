#!/usr/bin/env bash
# Installs the build tree into a temporary prefix, builds tests/package/consumer against it
# with find_package(furrow COMPONENTS terrain_db streaming) while CGAL, GDAL, assimp and OpenGL
# cannot be found (a consumer of those components must not need them), and runs it on the
# golden world.
set -euo pipefail
build="$1" source="$2"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
# The consumer is built with the same compiler flags (a sanitize build's libraries need them).
cache_value() { sed -n "s/^$1:[A-Z]*=//p" "$build/CMakeCache.txt" | head -n 1; }
cmake -S "$source/tests/package/consumer" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_COMPILER="$(cache_value CMAKE_CXX_COMPILER)" -DCMAKE_CXX_FLAGS="$(cache_value CMAKE_CXX_FLAGS)" \
  -DCMAKE_EXE_LINKER_FLAGS="$(cache_value CMAKE_EXE_LINKER_FLAGS)" \
  -DCMAKE_DISABLE_FIND_PACKAGE_CGAL=ON -DCMAKE_DISABLE_FIND_PACKAGE_GDAL=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_assimp=ON -DCMAKE_DISABLE_FIND_PACKAGE_OpenGL=ON >/dev/null
cmake --build "$tmp/consumer" -j2 >/dev/null
cp "$source/tests/data/golden_v1.furrow" "$tmp/world.furrow"
"$tmp/consumer/consumer" "$tmp/world.furrow"
