# Robot description: the camera mount and the wheels.
# base_from_camera: pose of the camera OPTICAL frame (z forward, x right, y down) in the base
# frame (x forward, y left, z up, on the floor between the wheels); m and rad,
# R = Rz(yaw) Ry(pitch) Rx(roll). roll = yaw = -pi/2 is a level camera looking along base x.
# This example: TurtleBot 2 (Kobuki base) with the camera 0.1 m ahead at 0.25 m height.
base_from_camera: {x: 0.1, y: 0.0, z: 0.25, roll: -1.5707963, pitch: 0.0, yaw: -1.5707963}
wheel_radius: 0.035        # m
wheel_separation: 0.230    # m, between the wheel contact points
ticks_per_revolution: 2578.33   # optional, encoder ticks per wheel turn (default: Kobuki's)
