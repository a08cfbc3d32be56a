# Camera calibration in ROS camera_info form (what `rosrun camera_calibration cameracalibrator.py`
# writes). The thesis's RealSense D435 colour stream at 640x480, fx = fy = 615, no distortion.
# ROS puts pixel (0,0) at the centre of the top-left pixel: the principal point below is
# 319.5, 239.5; tagnav adds 0.5 on loading (its (0,0) is the pixel's corner), giving 320, 240.
image_width: 640
image_height: 480
camera_name: d435_color
camera_matrix:
  rows: 3
  cols: 3
  data: [615.0, 0.0, 319.5, 0.0, 615.0, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [615.0, 0.0, 319.5, 0.0, 0.0, 615.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
