%YAML:1.0
---
# The same camera as camera.yaml in OpenCV's calibration output form (cv::FileStorage).
# The %YAML:1.0 directive and !!opencv-matrix tags are accepted; extra OpenCV keys are ignored.
calibration_time: "2026-01-01 12:00:00"
image_width: 640
image_height: 480
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 615., 0., 319.5, 0., 615., 239.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
avg_reprojection_error: 0.25
