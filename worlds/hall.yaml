# A building's hall for walk-throughs (`tagnav sim --walkthrough`): a 12 m x 8 m room around
# a 6 m x 2 m core, so a loop corridor 3 m wide; walls 2.6 m tall as in a building. 30
# tag36h11 tags of 20 cm stuck up at random-looking heights (0.3-1.0 m) on the outer walls
# and the core, as someone would who does not survey them; a TurtleBot 2 (camera at 0.25 m)
# for the ground-robot drive, a person at head height for the hand-held one.
name: hall
description: 12 m x 8 m hall around a 6 m x 2 m core (a 3 m loop corridor), 30 tag36h11 20 cm tags at 0.3-1.0 m; walk-throughs
robot: turtlebot2
texture_seed: 41
walls:
  height: 2.6
  points: [[0, 0], [12, 0], [12, 8], [0, 8]]
obstacles:
  - name: core
    height: 2.6
    points: [[3, 3], [9, 3], [9, 5], [3, 5]]
tags:
  - {id: 0, family: tag36h11, size: 0.2, on: {edge: 0, along: 1.1, z: 0.45}}
  - {id: 1, family: tag36h11, size: 0.2, on: {edge: 0, along: 3.0, z: 0.85}}
  - {id: 2, family: tag36h11, size: 0.2, on: {edge: 0, along: 5.2, z: 0.35}}
  - {id: 3, family: tag36h11, size: 0.2, on: {edge: 0, along: 7.1, z: 0.7}}
  - {id: 4, family: tag36h11, size: 0.2, on: {edge: 0, along: 9.0, z: 0.5}}
  - {id: 5, family: tag36h11, size: 0.2, on: {edge: 0, along: 10.9, z: 0.95}}
  - {id: 6, family: tag36h11, size: 0.2, on: {edge: 1, along: 1.4, z: 0.4}}
  - {id: 7, family: tag36h11, size: 0.2, on: {edge: 1, along: 3.3, z: 0.8}}
  - {id: 8, family: tag36h11, size: 0.2, on: {edge: 1, along: 4.9, z: 0.3}}
  - {id: 9, family: tag36h11, size: 0.2, on: {edge: 1, along: 6.6, z: 0.6}}
  - {id: 10, family: tag36h11, size: 0.2, on: {edge: 2, along: 1.0, z: 0.55}}
  - {id: 11, family: tag36h11, size: 0.2, on: {edge: 2, along: 2.9, z: 0.9}}
  - {id: 12, family: tag36h11, size: 0.2, on: {edge: 2, along: 4.8, z: 0.4}}
  - {id: 13, family: tag36h11, size: 0.2, on: {edge: 2, along: 7.0, z: 0.75}}
  - {id: 14, family: tag36h11, size: 0.2, on: {edge: 2, along: 9.1, z: 0.35}}
  - {id: 15, family: tag36h11, size: 0.2, on: {edge: 2, along: 11.0, z: 0.65}}
  - {id: 16, family: tag36h11, size: 0.2, on: {edge: 3, along: 1.3, z: 0.85}}
  - {id: 17, family: tag36h11, size: 0.2, on: {edge: 3, along: 3.2, z: 0.45}}
  - {id: 18, family: tag36h11, size: 0.2, on: {edge: 3, along: 5.0, z: 1.0}}
  - {id: 19, family: tag36h11, size: 0.2, on: {edge: 3, along: 6.8, z: 0.5}}
  - {id: 20, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 0, along: 0.8, z: 0.6}}
  - {id: 21, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 0, along: 2.6, z: 0.35}}
  - {id: 22, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 0, along: 4.1, z: 0.9}}
  - {id: 23, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 0, along: 5.4, z: 0.5}}
  - {id: 24, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 1, along: 1.0, z: 0.7}}
  - {id: 25, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 2, along: 0.9, z: 0.4}}
  - {id: 26, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 2, along: 2.7, z: 0.8}}
  - {id: 27, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 2, along: 4.3, z: 0.3}}
  - {id: 28, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 2, along: 5.5, z: 0.65}}
  - {id: 29, family: tag36h11, size: 0.2, on: {obstacle: core, edge: 3, along: 1.1, z: 0.55}}
places:
  start: {x: 1.5, y: 1.5, theta: 0.0}
light:
  ambient: 0.5
  lamps:
    - {x: 1.5, y: 1.5, z: 2.5, power: 1.5}
    - {x: 6.0, y: 1.5, z: 2.5, power: 1.5}
    - {x: 10.5, y: 1.5, z: 2.5, power: 1.5}
    - {x: 10.5, y: 6.5, z: 2.5, power: 1.5}
    - {x: 6.0, y: 6.5, z: 2.5, power: 1.5}
    - {x: 1.5, y: 6.5, z: 2.5, power: 1.5}
# Once around the corridor and on to the first corner again (the loop closes on tags seen
# at the start), looking around at two corners.
tour:
  - {x: 6.0, y: 1.4}
  - {x: 10.5, y: 1.5, spin: 1.57}
  - {x: 10.5, y: 4.0}
  - {x: 10.5, y: 6.5}
  - {x: 6.0, y: 6.6}
  - {x: 1.5, y: 6.5, spin: 1.57}
  - {x: 1.5, y: 4.0}
  - {x: 1.5, y: 1.5}
  - {x: 6.0, y: 1.4}
