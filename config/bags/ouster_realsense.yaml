# Topic mapping for `semfuse run --bag BAG.mcap --topics config/bags/ouster_realsense.yaml`:
# an Ouster OS0-128 with the ouster-ros driver, an Intel RealSense D435/D455 with
# realsense2_camera (ROS 2 Humble, align_depth.enable:=true), a FLIR Boson with a
# mono16 driver, and a LiDAR-inertial odometry (FAST-LIO, KISS-ICP, ...) for the trajectory.
# docs/robot.md explains every field; `semfuse info BAG.mcap` lists a bag's topics.
label_space: semfuse15
base_frame: base_link        # the frame the trajectory moves; every sensor's frame is found
tf_static: /tf_static        # in it through /tf_static (the drivers and the robot's URDF)
trajectory:
  odometry: /odometry        # nav_msgs/Odometry of base_link (or of a frame rigidly on it)
  # pose: /pose              # geometry_msgs/PoseStamped instead
  # tf_world: odom           # or /tf's odom -> base_link
lidars:
  - name: os0-128
    topic: /ouster/points    # organized 128 x 1024, fields x y z intensity t ring ...
    model: os0-128
    rate_hz: 10
    width: 1024              # range-image columns (the lidar_mode's)
    # frame: os_sensor       # default: the clouds' header.frame_id
    # beam_elevations_deg: [...]  # default: estimated from the first scans
cameras:
  - name: realsense
    kind: rgbd
    image: /camera/camera/color/image_raw
    depth: /camera/camera/aligned_depth_to_color/image_raw   # 16UC1 mm, aligned to colour
    info: /camera/camera/color/camera_info
    depth_unit_m: 0.001
  - name: thermal
    kind: thermal
    image: /flir_boson/image_raw       # mono16
    info: /flir_boson/camera_info
    thermal_unit_K: 0.01               # the camera's radiometric scale (Boson: centikelvin)
