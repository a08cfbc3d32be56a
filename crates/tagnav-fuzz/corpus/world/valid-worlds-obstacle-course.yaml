# In the spirit of the thesis's chapter 2 (fig. 2.18): a 5 m x 5 m course with unknown
# obstacles, one of them a U (concave, opening toward the start), a TurtleBot 3 Burger, one
# start and destinations A, B, C; tags on the walls and obstacles (at the Burger's camera
# height, 0.15 m) so that the robot can also navigate on its own localization. The forward
# camera sees only +-27 degrees, so tags 10-15 sit where the routes to A, B and C would
# otherwise drive seconds without one in view (measured: up to 11 s, estimate 0.1-0.24 m
# off): inside the U (seen from the start), on the box and the pillar faces that the routes
# run toward, and near each goal (A: the south wall ahead; C: both walls of the corner ahead).
name: obstacle-course
description: 5 m x 5 m course, U-shaped trap and other obstacles, Burger robot, start and goals A, B, C
robot: burger
texture_seed: 37
walls:
  height: 0.5
  points: [[0, 0], [5, 0], [5, 5], [0, 5]]
obstacles:
  - name: u-trap
    height: 0.35
    points: [[2.2, 1.9], [2.8, 1.9], [2.8, 3.1], [2.2, 3.1], [2.2, 2.9], [2.6, 2.9], [2.6, 2.1], [2.2, 2.1]]
  - name: box
    height: 0.35
    points: [[1.2, 0.8], [1.7, 0.8], [1.7, 1.3], [1.2, 1.3]]
  - name: pillar
    height: 0.35
    points: [[4.1, 1.2], [4.012, 1.412], [3.8, 1.5], [3.588, 1.412], [3.5, 1.2], [3.588, 0.988], [3.8, 0.9], [4.012, 0.988]]
  - name: long-wall
    height: 0.35
    points: [[1.0, 3.6], [3.2, 3.6], [3.2, 3.8], [1.0, 3.8]]
tags:
  - {id: 0, family: tag36h11, size: 0.14, on: {edge: 0, along: 1.2, z: 0.15}}
  - {id: 1, family: tag36h11, size: 0.14, on: {edge: 0, along: 3.6, z: 0.15}}
  - {id: 2, family: tag36h11, size: 0.14, on: {edge: 1, along: 1.2, z: 0.15}}
  - {id: 3, family: tag36h11, size: 0.14, on: {edge: 1, along: 3.6, z: 0.15}}
  - {id: 4, family: tag36h11, size: 0.14, on: {edge: 2, along: 1.2, z: 0.15}}
  - {id: 5, family: tag36h11, size: 0.14, on: {edge: 2, along: 3.6, z: 0.15}}
  - {id: 6, family: tag36h11, size: 0.14, on: {edge: 3, along: 1.2, z: 0.15}}
  - {id: 7, family: tag36h11, size: 0.14, on: {edge: 3, along: 3.6, z: 0.15}}
  - {id: 8, family: tag36h11, size: 0.14, on: {obstacle: u-trap, edge: 1, along: 0.6, z: 0.15}}
  - {id: 9, family: tag36h11, size: 0.14, on: {obstacle: long-wall, edge: 0, along: 1.1, z: 0.15}}
  - {id: 10, family: tag36h11, size: 0.14, on: {obstacle: u-trap, edge: 5, along: 0.4, z: 0.15}}
  - {id: 11, family: tag36h11, size: 0.14, on: {obstacle: box, edge: 2, along: 0.25, z: 0.15}}
  - {id: 12, family: tag36h11, size: 0.14, on: {edge: 0, along: 2.1, z: 0.15}}
  - {id: 13, family: tag36h11, size: 0.14, on: {obstacle: pillar, edge: 3, along: 0.115, z: 0.15}}
  - {id: 14, family: tag36h11, size: 0.14, on: {edge: 1, along: 4.75, z: 0.15}}
  - {id: 15, family: tag36h11, size: 0.14, on: {edge: 2, along: 0.25, z: 0.15}}
places:
  start: {x: 0.6, y: 2.5, theta: 0.0}
  A: {x: 2.0, y: 0.5}
  B: {x: 3.4, y: 2.5}
  C: {x: 4.3, y: 4.3}
light:
  ambient: 0.55
  lamps: [{x: 2.5, y: 2.5, z: 3.0, power: 3.0}]
