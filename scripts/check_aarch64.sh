#!/usr/bin/env bash
# Compiles the ROS-free core (src/{dataset,forest,geometry,io,map,pipeline,ransac,rgb,synthetic}) for aarch64 with
# Debian's cross compiler (g++-aarch64-linux-gnu, installed here when missing), object code at -O2 with OpenMP,
# against the host's architecture-independent headers (Eigen, OpenCV, PCL, Boost): the x86-only code (SSE2,
# target_clones("avx2")) must fall back to portable code there. Nothing is linked and nothing runs (no aarch64
# libraries or emulator): a check that the build does not fail on an aarch64 robot, not a test of its results.
#
#   bash scripts/check_aarch64.sh        exit status 1 when a file does not compile; one line per file
set -euo pipefail
cd "$(dirname "$0")/.."
CXX=aarch64-linux-gnu-g++
if ! command -v "$CXX" >/dev/null; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends g++-aarch64-linux-gnu >/dev/null
fi
# Only the header trees the core includes, not /usr/include itself (its glibc headers are the host's).
inc=$(mktemp -d)
trap 'rm -rf "$inc"' EXIT
ln -s /usr/include/boost "$inc/boost"
ln -s /usr/include/flann "$inc/flann" 2>/dev/null || true
opencv_config=$(dirname "$(find /usr/include -path '*opencv4/opencv2/cvconfig.h' | head -1)")
flags=(-std=c++17 -O2 -fopenmp -DNDEBUG -Iinclude -Isrc -isystem /usr/include/eigen3 -isystem /usr/include/opencv4
  -isystem "$(dirname "$opencv_config")" -isystem /usr/include/pcl-1.13 -isystem "$inc")
"$CXX" --version | head -1
status=0
for f in src/{dataset,forest,geometry,io,map,pipeline,ransac,rgb,synthetic}/*.cpp; do
  if out=$("$CXX" "${flags[@]}" -c "$f" -o /dev/null 2>&1); then
    echo "aarch64: $f ok"
  else
    echo "aarch64: $f FAILED"; echo "$out" | head -20; status=1
  fi
done
exit $status
