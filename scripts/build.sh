#!/usr/bin/env bash
# Installs the Debian packages (scripts/install_deps.sh) and builds the package without a catkin workspace
# into build/ (tools in build/devel/lib/btrf_relocalization/), through ccache, with the tests and their fixtures.
# usage: build.sh [--no-tests]   (--no-tests: the library, the nodelet, the node and the tools only, what
#                                 scripts/demo.sh runs: about half the build)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
mkdir -p build
# ccache (in build_ccache/ of this clone unless CCACHE_DIR says otherwise): a rebuild, and the ROS-free build of
# run_hardening.sh noros, reuse the objects whose preprocessed source did not change.
export CCACHE_DIR=${CCACHE_DIR:-$PWD/build_ccache}
if ! cmake -S . -B build -DCATKIN_ENABLE_TESTING=ON -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER_LAUNCHER=ccache \
    >build/cmake.log 2>&1; then
  cat build/cmake.log
  exit 1
fi
cmake --build build -j"$(nproc)"
[ "${1:-}" = "--no-tests" ] && exit 0
# The tests and their fixture models: not in `all` (catkin's convention), in `tests`.
cmake --build build -j"$(nproc)" --target tests
