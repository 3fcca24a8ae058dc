#!/usr/bin/env bash
# Sets everything up (Debian packages, build) and runs every test with ctest. Exit status: ctest's.
# The tests on real data need ../shared/data (7-Scenes redkitchen); they fail loudly without it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
cd build  # not ctest --test-dir: CMake 3.18 (Debian 11) has no such option
ctest --output-on-failure --timeout 900 -j"$(nproc)"
