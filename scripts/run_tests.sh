#!/usr/bin/env bash
# Sets everything up (Debian packages, build) and runs every test with ctest. Exit status: ctest's.
# The tests on real data need ../shared/data (7-Scenes redkitchen); they fail loudly without it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
ctest --test-dir build --output-on-failure --timeout 900 -j"$(nproc)"
