//! YAML files a user writes: camera calibration (ROS `camera_info`, OpenCV), tag map,
//! robot description. (Filled in by issue 3.)
