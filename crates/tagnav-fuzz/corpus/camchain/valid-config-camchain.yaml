# A Kalibr camera chain (camchain-imucam.yaml form): two forward-looking fisheye cameras,
# 6 cm apart, on a body whose frame is the IMU's (x forward, y left, z up).
# Read by `tagnav_io::read_camchain`; format: crates/tagnav-io/src/camchain.rs.
cam0:
  camera_model: pinhole
  distortion_model: equidistant
  distortion_coeffs: [-0.013, 0.021, -0.012, 0.0025]
  intrinsics: [285.72, 285.91, 319.32, 239.61]
  resolution: [640, 480]
  T_cam_imu:
  - [0.0, -1.0, 0.0, 0.03]
  - [0.0, 0.0, -1.0, 0.0]
  - [1.0, 0.0, 0.0, -0.05]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [1]
  rostopic: /cam0/image_raw
  timeshift_cam_imu: 0.0
cam1:
  camera_model: pinhole
  distortion_model: equidistant
  distortion_coeffs: [-0.011, 0.018, -0.010, 0.0021]
  intrinsics: [286.10, 286.30, 321.05, 240.42]
  resolution: [640, 480]
  T_cam_imu:
  - [0.0, -1.0, 0.0, -0.03]
  - [0.0, 0.0, -1.0, 0.0]
  - [1.0, 0.0, 0.0, -0.05]
  - [0.0, 0.0, 0.0, 1.0]
  T_cn_cnm1:
  - [1.0, 0.0, 0.0, -0.06]
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [0]
  rostopic: /cam1/image_raw
  timeshift_cam_imu: 0.0
