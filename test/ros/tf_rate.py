#!/usr/bin/python3
"""Helpers of tf_rate.sh (Debian's python3: the ROS modules are there).

  tf_rate.py odom BAG             publish odom -> <image frame> (the bag's ground truth map_gt -> camera_gt) at each
                                  camera_info stamp, as an odometry stack beside the camera would
  tf_rate.py count TOPIC OUT      count the RelocalizationResult messages on TOPIC; write the count to OUT on SIGINT
"""
import signal
import sys

import rospy


def odom(bag_path):
    import rosbag
    from geometry_msgs.msg import TransformStamped
    from sensor_msgs.msg import CameraInfo
    from tf2_msgs.msg import TFMessage
    truth = {}
    with rosbag.Bag(bag_path) as bag:
        for _, msg, _ in bag.read_messages(topics=["/tf"]):
            for t in msg.transforms:
                if t.header.frame_id == "map_gt" and t.child_frame_id == "camera_gt":
                    truth[t.header.stamp.to_nsec()] = t.transform
    rospy.init_node("simulated_odom")
    tf_pub = rospy.Publisher("/tf", TFMessage, queue_size=100)

    def on_info(info):
        pose = truth.get(info.header.stamp.to_nsec())
        if pose is None:
            return
        t = TransformStamped()
        t.header.stamp = info.header.stamp
        t.header.frame_id = "odom"
        t.child_frame_id = info.header.frame_id
        t.transform = pose
        tf_pub.publish(TFMessage(transforms=[t]))

    rospy.Subscriber("/camera/rgb/camera_info", CameraInfo, on_info, queue_size=10)
    rospy.spin()


def count(topic, out):
    from btrf_relocalization.msg import RelocalizationResult
    n = [0, 0]

    def on_result(r):
        n[0] += 1
        n[1] += 1 if r.success else 0

    def write(*_):
        with open(out, "w") as f:
            f.write("%d %d\n" % (n[0], n[1]))
        rospy.signal_shutdown("done")

    rospy.init_node("count_results", anonymous=True, disable_signals=True)
    rospy.Subscriber(topic, RelocalizationResult, on_result, queue_size=100)
    signal.signal(signal.SIGINT, write)
    signal.signal(signal.SIGTERM, write)
    while not rospy.is_shutdown():
        signal.pause()


if __name__ == "__main__":
    if sys.argv[1] == "odom":
        odom(sys.argv[2])
    else:
        count(sys.argv[2], sys.argv[3])
