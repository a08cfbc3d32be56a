# The thesis-lab error profile (`tagnav sim --errors thesis-lab`), written out: the same
# figures as tagnav_sim::ErrorProfile::thesis_lab() (a test checks they agree). Use it as
# the start of your own profile: `tagnav sim --errors-file my-lab.yaml`. Every field is
# optional (missing = 0, i.e. that error source off); angles in radians, lengths in metres.
# The models and the sources of the figures: crates/tagnav-sim/src/errors.rs.
map:                              # the survey of the tag map (Vicon)
  position_sigma_m: 0.003         # per in-plane axis; out of the wall one-sided
  rotation_sigma_rad: 0.0087266   # 0.5 deg about the tag's normal
  tilt_sigma_rad: 0.0087266       # 0.5 deg about each in-plane axis
camera:                           # D435 colour, data-sheet intrinsics; mount from the URDF
  focal_sigma: 0.015              # relative (data-sheet intrinsics)
  principal_sigma_px: 4.0
  distortion_sigma: 0.02          # error of k1 in the calibration the robot is told
  mount_position_sigma_m: 0.01
  mount_yaw_sigma_rad: 0.0261799  # 1.5 deg
  mount_tilt_sigma_rad: 0.0087266 # 0.5 deg, roll and pitch
  vibration_sigma_rad: 0.0052360  # 0.3 deg per frame, roll and pitch
  vibration_hz: 6.0               # the sway's frequency: the camera turns during exposure
timing:                           # frames stamped on arrival
  camera_offset_s: 0.08           # mean stamp lag behind mid-exposure
  camera_offset_sigma_s: 0.02     # run to run
  jitter_s: 0.003
  late_rate: 0.02
  late_s: 0.15
  drop_rate: 0.01
odometry:                         # Kobuki wheels
  wheel_radius_sigma: 0.01
  wheel_separation_sigma: 0.01
  turn_slip: 0.02
  accel_slip_s: 0.005
floor:
  tilt_sigma_rad: 0.0052360       # 0.3 deg RMS slope per axis
  wavelength_m: 1.0
optics:                           # image formation of the rendered camera
  readout_s: 0.025                # rolling shutter, first row to last
  defocus_sigma_px: 0.7           # lens blur
  vignetting: 0.3                 # light lost at the corner
  light_variation: 0.25           # across the room
