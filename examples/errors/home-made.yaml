# The home-made error profile (`tagnav sim --errors home-made`), written out: the same
# figures as tagnav_sim::ErrorProfile::home_made() (a test checks they agree). Tags placed
# by hand and measured with a tape measure, the camera calibrated once with a printed
# checkerboard, the mount measured with a ruler. Angles in radians, lengths in metres;
# the models: crates/tagnav-sim/src/errors.rs.
map:
  position_sigma_m: 0.015         # tape measure from two walls
  rotation_sigma_rad: 0.0349066   # 2 deg, stuck by eye
  tilt_sigma_rad: 0.0261799       # 1.5 deg
camera:
  focal_sigma: 0.01
  principal_sigma_px: 4.0
  distortion_sigma: 0.03
  mount_position_sigma_m: 0.01
  mount_yaw_sigma_rad: 0.0349066  # 2 deg
  mount_tilt_sigma_rad: 0.0174533 # 1 deg
  vibration_sigma_rad: 0.0052360  # 0.3 deg
  vibration_hz: 6.0
timing:
  camera_offset_s: 0.08
  camera_offset_sigma_s: 0.02
  jitter_s: 0.003
  late_rate: 0.02
  late_s: 0.15
  drop_rate: 0.01
odometry:
  wheel_radius_sigma: 0.02
  wheel_separation_sigma: 0.02
  turn_slip: 0.03
  accel_slip_s: 0.005
floor:
  tilt_sigma_rad: 0.0087266       # 0.5 deg
  wavelength_m: 1.0
optics:
  readout_s: 0.025
  defocus_sigma_px: 0.7
  vignetting: 0.3
  light_variation: 0.35
