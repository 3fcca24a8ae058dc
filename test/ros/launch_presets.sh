#!/usr/bin/env bash
# relocalizer.launch's driver presets and arguments, as roslaunch resolves them (no master needed): the topics
# each driver preset subscribes to, an explicit *_topic overriding the preset, the parameters of the
# use_depth / publish_tf / image_transport arguments, and (both launch files) model and learn_structure from
# config:=FILE unless given as arguments.
#   test/ros/launch_presets.sh BUILD_DIR
set -uo pipefail
set +u
# shellcheck disable=SC1091
source "$1/devel/setup.bash"
set -u
export ROS_HOME="$1/ros_home_presets" ROS_HOSTNAME=localhost
fail=0
expect() {  # driver, extra args, expected remaps...
  local driver=$1 extra=$2; shift 2
  local args
  args=$(roslaunch --args /relocalizer btrf_relocalization relocalizer.launch model:=/tmp/m.btrf driver:="$driver" \
         $extra 2>&1)
  for want in "$@"; do
    grep -q -- "$want" <<<"$args" || { echo "FAILED: driver $driver $extra: no '$want' in: $args"; fail=1; }
  done
}
expect openni2 "" rgb/image:=/camera/rgb/image_rect_color depth/image:=/camera/depth_registered/image_raw \
  rgb/camera_info:=/camera/rgb/camera_info
expect realsense "" rgb/image:=/camera/color/image_raw depth/image:=/camera/aligned_depth_to_color/image_raw \
  rgb/camera_info:=/camera/color/camera_info
expect azure_kinect "camera:=/k4a" rgb/image:=/k4a/rgb/image_raw depth/image:=/k4a/depth_to_rgb/image_raw
expect realsense "rgb_topic:=color/image_rect" rgb/image:=/camera/color/image_rect
params=$(roslaunch --dump-params btrf_relocalization relocalizer.launch model:=/tmp/m.btrf use_depth:=false \
         publish_tf:=false image_transport:=compressed 2>&1)
for want in "/relocalizer/use_depth: false" "/relocalizer/publish_tf: false" "/relocalizer/image_transport: compressed"; do
  grep -q -- "$want" <<<"$params" || { echo "FAILED: no '$want' in the parameters"; fail=1; }
done
# models:= several files, relative ones taken from the directory roslaunch runs in, as model:= is.
params=$(cd /tmp && roslaunch --dump-params btrf_relocalization relocalizer.launch models:=/a/kitchen.btrf,rooms/office.btrf 2>&1)
grep -q -- "/relocalizer/model: /a/kitchen.btrf,/tmp/rooms/office.btrf" <<<"$params" ||
  { echo "FAILED: models:= gave $(grep relocalizer/model: <<<"$params")"; fail=1; }
# config:=FILE with model and learn_structure: empty arguments leave them, given ones win (both launch files).
config=$(mktemp --suffix=.yaml)
printf 'model: /c/model.btrf\nlearn_structure: /c/structure.btrf\n' >"$config"
for launch in relocalizer.launch evaluate_bag.launch; do
  params=$(roslaunch --dump-params btrf_relocalization $launch config:="$config" bag:=/b.bag result_json:=/r.json \
           2>&1)
  for want in "/relocalizer/model: /c/model.btrf" "/relocalizer/learn_structure: /c/structure.btrf"; do
    grep -q -- "$want" <<<"$params" || { echo "FAILED: $launch config:= : no '$want' in the parameters"; fail=1; }
  done
  params=$(roslaunch --dump-params btrf_relocalization $launch config:="$config" bag:=/b.bag result_json:=/r.json \
           model:=/a/m.btrf learn_structure:=/a/s.btrf 2>&1)
  for want in "/relocalizer/model: /a/m.btrf" "/relocalizer/learn_structure: /a/s.btrf"; do
    grep -q -- "$want" <<<"$params" || { echo "FAILED: $launch arguments over config:= : no '$want'"; fail=1; }
  done
done
rm -f "$config"
if roslaunch --args /relocalizer btrf_relocalization relocalizer.launch model:=/tmp/m.btrf driver:=nosuch >/dev/null 2>&1; then
  echo "FAILED: an unknown driver preset was accepted"; fail=1
fi
[ $fail -eq 0 ] && echo "launch_presets: passed"
exit $fail
