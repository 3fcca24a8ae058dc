#!/usr/bin/env bash
# Installs every Debian package that the build, the tests and the demo of btrf_relocalization need.
# Idempotent: on a complete system it only checks (about a second). Run as root (or with sudo).
set -euo pipefail

PACKAGES=(
  # build
  build-essential cmake pkg-config
  # compiler cache: the ROS-free build (run_hardening.sh noros) reuses build/'s objects (scripts/build.sh)
  ccache
  # core library
  libeigen3-dev libopencv-dev
  # ROS 1 (Debian's own packages)
  catkin ros-message-generation ros-message-runtime libroscpp-dev libnodeletlib-dev libnodeletlib-tools
  pluginlib-dev libmessage-filters-dev libcv-bridge-dev libimage-geometry-dev libimage-transport-dev libtf2-ros-dev
  libdiagnostic-updater-dev
  libdynamic-reconfigure-config-init-mutex-dev python3-dynamic-reconfigure
  ros-geometry-msgs ros-std-msgs ros-sensor-msgs ros-std-srvs librosbag-dev python3-rosbag
  # the map cloud (voxel filter, PCD files) and its ROS message
  libpcl-dev libpcl-conversions-dev
  # nearest map points of the map refinement (exact kd-tree, header only)
  libnanoflann-dev
  # the command-line tools the docs use (rosrun, rospack, rosservice call, rostopic pub/echo, rosnode) and the Python message
  # classes they need to load the package's and the standard types
  rosbash rospack-tools python3-rosservice python3-rostopic python3-rosnode python3-geometry-msgs python3-sensor-msgs python3-std-msgs
  python3-std-srvs python3-tf2-msgs python3-diagnostic-msgs
  # tests
  libgtest-dev googletest librostest-dev python3-rostest
  # hardening (scripts/run_hardening.sh, scripts/fuzz.sh): clang with libFuzzer and the sanitizer runtimes,
  # libomp with libarcher (OpenMP under ThreadSanitizer), llvm-symbolizer for the reports: the release's LLVM
  clang
)
# The LLVM of each release (Debian 12: 14; scripts/test_debian_release.sh builds on 11 and 13 too).
. /etc/os-release 2>/dev/null || true
# catkin-tools (`catkin build` in the workspace test) is packaged from Debian 12 on.
case "${VERSION_CODENAME:-bookworm}" in
  bullseye) PACKAGES+=(libclang-common-11-dev libomp-11-dev llvm-11) ;;
  trixie) PACKAGES+=(libclang-rt-19-dev libomp-19-dev llvm-19 catkin-tools) ;;
  *) PACKAGES+=(libclang-rt-14-dev libomp-14-dev llvm-14 catkin-tools) ;;
esac

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep "install ok installed" >/dev/null; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install_deps: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install_deps: done"
