# The thesis's large arena (chapter 3): about 30 m2, six tagStandard41h12 tags of 9 cm far
# apart; the robot is driven by hand on an arbitrary path and sees a tag only now and then.
name: large-arena
description: 6 m x 5 m arena, 6 tagStandard41h12 9 cm tags far apart; hand-driven tour
robot: turtlebot2
texture_seed: 23
walls:
  height: 0.6
  points: [[0, 0], [6, 0], [6, 5], [0, 5]]
tags:
  - {id: 0, family: tagStandard41h12, size: 0.09, on: {edge: 0, along: 1.5, z: 0.25}}
  - {id: 1, family: tagStandard41h12, size: 0.09, on: {edge: 0, along: 4.5, z: 0.25}}
  - {id: 2, family: tagStandard41h12, size: 0.09, on: {edge: 1, along: 2.5, z: 0.25}}
  - {id: 3, family: tagStandard41h12, size: 0.09, on: {edge: 2, along: 1.5, z: 0.25}}
  - {id: 4, family: tagStandard41h12, size: 0.09, on: {edge: 2, along: 4.5, z: 0.25}}
  - {id: 5, family: tagStandard41h12, size: 0.09, on: {edge: 3, along: 2.5, z: 0.25}}
places:
  start: {x: 1.0, y: 1.0, theta: 0.0}
  centre: {x: 3.0, y: 2.5}
light:
  ambient: 0.45
  lamps:
    - {x: 1.5, y: 1.5, z: 2.5, power: 2.0}
    - {x: 4.5, y: 3.5, z: 2.5, power: 1.2}
# The `tour` driver's pseudo-hand-driven path: drive, stop, look around, go on.
tour:
  - {x: 3.0, y: 0.9}
  - {x: 4.9, y: 1.1, pause: 1.5}
  - {x: 5.0, y: 2.5, spin: 1.57}
  - {x: 4.6, y: 3.9, pause: 1.0}
  - {x: 3.0, y: 4.1}
  - {x: 1.3, y: 3.8, spin: -3.14}
  - {x: 2.2, y: 2.6, pause: 2.0}
  - {x: 3.8, y: 2.4, spin: 3.14}
  - {x: 1.2, y: 1.6}
  - {x: 1.0, y: 1.0, pause: 1.0}
