# Every camera frame perceived and fused (10 Hz): more than the two cores can sustain beside
# the LiDAR path; the camera threads fall behind and drop their oldest frames (counted).
cameras:
  rate_hz: 0
