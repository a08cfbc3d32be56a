# The thesis's small arena (chapter 3, simulated): 2 m x 2 m, nine tag36h11 tags of 14 cm
# around the walls at the TurtleBot 2's camera height (0.25 m). The robot drives the `circle`
# driver's default circle (0.3 m radius about the centre at 0.2 m/s, counter-clockwise from
# the start); a tag is wholly in view in every frame. (For a 0.5 m circle none of the nine-tag
# placements we searched keeps one wholly in the 55-degree view all the time.)
name: small-arena
description: 2 m x 2 m arena, 9 tag36h11 14 cm tags at camera height; 0.3 m circle drive about the centre
robot: turtlebot2
texture_seed: 11
walls:
  height: 0.5
  points: [[0, 0], [2, 0], [2, 2], [0, 2]]
tags:
  # Nine tags 40 degrees apart as seen from the centre (first at 22 degrees), so that the
  # camera, looking along the circle, always has one wholly in view.
  - {id: 0, family: tag36h11, size: 0.14, on: {edge: 1, along: 1.404, z: 0.25}}
  - {id: 1, family: tag36h11, size: 0.14, on: {edge: 2, along: 0.468, z: 0.25}}
  - {id: 2, family: tag36h11, size: 0.14, on: {edge: 2, along: 1.213, z: 0.25}}
  - {id: 3, family: tag36h11, size: 0.14, on: {edge: 3, along: 0.219, z: 0.25}}
  - {id: 4, family: tag36h11, size: 0.14, on: {edge: 3, along: 1.035, z: 0.25}}
  - {id: 5, family: tag36h11, size: 0.14, on: {edge: 3, along: 1.9, z: 0.25}}
  - {id: 6, family: tag36h11, size: 0.14, on: {edge: 0, along: 0.859, z: 0.25}}
  - {id: 7, family: tag36h11, size: 0.14, on: {edge: 0, along: 1.625, z: 0.25}}
  - {id: 8, family: tag36h11, size: 0.14, on: {edge: 1, along: 0.675, z: 0.25}}
places:
  start: {x: 1.3, y: 1.0, theta: 1.5707963267948966}
  centre: {x: 1.0, y: 1.0}
light:
  ambient: 0.6
  lamps: [{x: 1.0, y: 1.0, z: 2.2, power: 1.2}]
