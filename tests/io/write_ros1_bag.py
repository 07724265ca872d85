#!/usr/bin/python3
"""Writes a ROS 1 bag with Debian's rosbag, as a Velodyne + RGB-D robot would record it,
for semfuse's ROS 1 bag reader: /tf_static, /odom, /velodyne_points (unorganized, ring and
per-point time), /camera/color/image_raw (rgb8), /camera/depth/image_rect_raw (16UC1),
/camera/color/camera_info.

Usage: write_ros1_bag.py OUT.bag none|bz2|lz4 [small]
(small: one scan of 2 columns and one camera frame, a seed for the fuzzer)
"""
import math
import struct
import sys

import rosbag
import rospy
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

out, compression = sys.argv[1], sys.argv[2]
small = len(sys.argv) > 3 and sys.argv[3] == "small"
T0 = 1700000000.0
BEAMS, COLUMNS = 16, (2 if small else 64)
ELEVATIONS = [math.radians(-15 + 2 * b) for b in range(BEAMS)]  # ring 0 = lowest, as Velodyne's driver


def stamp(t):
    return rospy.Time.from_sec(t)


with rosbag.Bag(out, "w", compression=compression, chunk_threshold=64 * 1024) as bag:
    tf = TransformStamped()
    tf.header = Header(stamp=stamp(T0), frame_id="base_link")
    tf.child_frame_id = "velodyne"
    tf.transform.translation.z = 0.3
    tf.transform.rotation.w = 1.0
    cam = TransformStamped()
    cam.header = Header(stamp=stamp(T0), frame_id="base_link")
    cam.child_frame_id = "camera_color_optical_frame"
    cam.transform.translation.x = 0.1
    cam.transform.rotation.x, cam.transform.rotation.y, cam.transform.rotation.z, cam.transform.rotation.w = -0.5, 0.5, -0.5, 0.5
    bag.write("/tf_static", TFMessage(transforms=[tf, cam]), stamp(T0))
    for k in range(3 if small else 21):
        o = Odometry()
        o.header = Header(stamp=stamp(T0 + 0.05 * k), frame_id="odom")
        o.child_frame_id = "base_link"
        o.pose.pose.position.x = 0.5 * 0.05 * k
        o.pose.pose.orientation.w = 1.0
        bag.write("/odom", o, stamp(T0 + 0.05 * k))
    fields = [PointField("x", 0, PointField.FLOAT32, 1), PointField("y", 4, PointField.FLOAT32, 1),
              PointField("z", 8, PointField.FLOAT32, 1), PointField("intensity", 12, PointField.FLOAT32, 1),
              PointField("ring", 16, PointField.UINT16, 1), PointField("time", 18, PointField.FLOAT32, 1)]
    for s in range(1 if small else 5):
        t_end = T0 + 0.1 + 0.1 * s  # Velodyne's driver stamps the end of the sweep
        data = bytearray()
        for u in range(COLUMNS):
            az = math.pi - (u + 0.5) * 2 * math.pi / COLUMNS
            for b in range(BEAMS):
                r = 4.0 + 0.1 * b
                el = ELEVATIONS[b]
                data += struct.pack("<ffffHf", r * math.cos(el) * math.cos(az), r * math.cos(el) * math.sin(az), r * math.sin(el),
                                    float(b), b, -0.1 + 0.1 * u / COLUMNS)
        c = PointCloud2(header=Header(stamp=stamp(t_end), frame_id="velodyne"), height=1, width=COLUMNS * BEAMS, fields=fields,
                        is_bigendian=False, point_step=22, row_step=22 * COLUMNS * BEAMS, data=bytes(data), is_dense=True)
        bag.write("/velodyne_points", c, stamp(t_end))
    for f in range(1 if small else 6):
        t = T0 + 0.1 + 0.15 * f
        h = Header(stamp=stamp(t), frame_id="camera_color_optical_frame")
        rgb = Image(header=h, height=4, width=6, encoding="rgb8", is_bigendian=0, step=18, data=bytes([10, 20, 30] * 24))
        depth = Image(header=h, height=4, width=6, encoding="16UC1", is_bigendian=0, step=12, data=struct.pack("<24H", *([1500 + f] * 24)))
        info = CameraInfo(header=h, height=4, width=6, distortion_model="plumb_bob", D=[0.0] * 5,
                          K=[5.0, 0, 3.0, 0, 5.0, 2.0, 0, 0, 1], R=[1, 0, 0, 0, 1, 0, 0, 0, 1], P=[5.0, 0, 3.0, 0, 0, 5.0, 2.0, 0, 0, 0, 1, 0])
        bag.write("/camera/color/image_raw", rgb, stamp(t))
        bag.write("/camera/depth/image_rect_raw", depth, stamp(t))
        bag.write("/camera/color/camera_info", info, stamp(t))
