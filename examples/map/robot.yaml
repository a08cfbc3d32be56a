# written by tagnav: pose of the camera's optical frame in the base frame (m, rad)
base_from_camera: {x: 0.1, y: 0.0, z: 0.3, roll: -1.5707963267948966, pitch: -6.661338147750939e-16, yaw: -1.5707963267948972}
wheel_radius: 0.035
wheel_separation: 0.23
ticks_per_revolution: 2578.33
