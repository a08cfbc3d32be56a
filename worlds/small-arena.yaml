# The thesis's small arena (chapter 3, simulated): 2 m x 2 m, nine tag36h11 tags of 14 cm
# around the walls at the TurtleBot 2's camera height (0.25 m). The robot drives a circle of
# 0.5 m radius about the centre at 0.2 m/s; a tag is in view in every frame.
name: small-arena
description: 2 m x 2 m arena, 9 tag36h11 14 cm tags at camera height; circle drive about the centre
robot: turtlebot2
texture_seed: 11
walls:
  height: 0.5
  points: [[0, 0], [2, 0], [2, 2], [0, 2]]
tags:
  - {id: 0, family: tag36h11, size: 0.14, on: {edge: 0, along: 0.55, z: 0.25}}
  - {id: 1, family: tag36h11, size: 0.14, on: {edge: 0, along: 1.45, z: 0.25}}
  - {id: 2, family: tag36h11, size: 0.14, on: {edge: 1, along: 0.55, z: 0.25}}
  - {id: 3, family: tag36h11, size: 0.14, on: {edge: 1, along: 1.45, z: 0.25}}
  - {id: 4, family: tag36h11, size: 0.14, on: {edge: 2, along: 0.55, z: 0.25}}
  - {id: 5, family: tag36h11, size: 0.14, on: {edge: 2, along: 1.45, z: 0.25}}
  - {id: 6, family: tag36h11, size: 0.14, on: {edge: 3, along: 0.55, z: 0.25}}
  - {id: 7, family: tag36h11, size: 0.14, on: {edge: 3, along: 1.45, z: 0.25}}
  - {id: 8, family: tag36h11, size: 0.14, on: {edge: 1, along: 1.0, z: 0.25}}
places:
  start: {x: 1.5, y: 1.0, theta: 1.5707963267948966}
  centre: {x: 1.0, y: 1.0}
light:
  ambient: 0.6
  lamps: [{x: 1.0, y: 1.0, z: 2.2, power: 1.2}]
