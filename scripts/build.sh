#!/usr/bin/env bash
# Installs the Debian packages (scripts/install_deps.sh) and builds the package without a catkin workspace
# into build/ (tools in build/devel/lib/btrf_relocalization/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
mkdir -p build
if ! cmake -S . -B build -DCATKIN_ENABLE_TESTING=ON -DCMAKE_BUILD_TYPE=Release >build/cmake.log 2>&1; then
  cat build/cmake.log
  exit 1
fi
cmake --build build -j"$(nproc)"
