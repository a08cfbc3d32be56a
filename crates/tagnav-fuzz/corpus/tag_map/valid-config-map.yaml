# Tag map: one entry per tag. Pose = map_from_tag of tagnav's tag frame (origin at the centre
# of the black border square, x right, y up, z out of the printed face), as
#   pose: {x, y, z, roll, pitch, yaw}   (m, rad; R = Rz(yaw) Ry(pitch) Rx(roll), the thesis's form)
# or
#   position: {x, y, z} and quaternion: {x, y, z, w}   (unit)
# size is the black border edge (m). position_sigma (m, optional) is the survey accuracy.
# This example: a 2 m x 2 m arena centred on the map origin, one tag36h11 14 cm tag per wall
# at 0.25 m height (the TurtleBot 2 camera's height), plus one given as a quaternion.
# Vertical wall tags: roll = pi/2; yaw = pi/2 faces +x, -pi/2 faces -x, pi faces +y, 0 faces -y.
tags:
  - id: 0          # west wall, facing +x
    family: tag36h11
    size: 0.14
    pose: {x: -1.0, y: 0.0, z: 0.25, roll: 1.5707963, pitch: 0.0, yaw: 1.5707963}
  - id: 1          # east wall, facing -x
    family: tag36h11
    size: 0.14
    pose: {x: 1.0, y: 0.0, z: 0.25, roll: 1.5707963, pitch: 0.0, yaw: -1.5707963}
  - id: 2          # south wall, facing +y
    family: tag36h11
    size: 0.14
    pose: {x: 0.0, y: -1.0, z: 0.25, roll: 1.5707963, pitch: 0.0, yaw: 3.1415927}
  - id: 3          # north wall, facing -y
    family: tag36h11
    size: 0.14
    pose: {x: 0.0, y: 1.0, z: 0.25, roll: 1.5707963, pitch: 0.0, yaw: 0.0}
    position_sigma: 0.005
  - id: 4          # west wall again, as position + quaternion (same orientation as id 0)
    family: tag36h11
    size: 0.14
    position: {x: -1.0, y: 0.5, z: 0.25}
    quaternion: {x: 0.5, y: 0.5, z: 0.5, w: 0.5}
