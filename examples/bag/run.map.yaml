# written by tagnav: map_from_tag of each tag (x right, y up, z out of the face)
tags:
  - id: 0
    family: tag36h11
    size: 0.14
    position: {x: 2.0, y: 1.404, z: 0.25}
    quaternion: {x: 0.5000000000000003, y: -0.5000000000000003, z: -0.5000000000000007, w: 0.5}
  - id: 1
    family: tag36h11
    size: 0.14
    position: {x: 1.532, y: 2.0, z: 0.25}
    quaternion: {x: 0.7071067811865475, y: 0.0, z: 0.0, w: 0.7071067811865475}
  - id: 2
    family: tag36h11
    size: 0.14
    position: {x: 0.7869999999999999, y: 2.0, z: 0.25}
    quaternion: {x: 0.7071067811865475, y: 0.0, z: 0.0, w: 0.7071067811865475}
  - id: 3
    family: tag36h11
    size: 0.14
    position: {x: 0.0, y: 1.781, z: 0.25}
    quaternion: {x: 0.5000000000000003, y: 0.5000000000000003, z: 0.5000000000000007, w: 0.5}
  - id: 4
    family: tag36h11
    size: 0.14
    position: {x: 0.0, y: 0.9650000000000001, z: 0.25}
    quaternion: {x: 0.5000000000000003, y: 0.5000000000000003, z: 0.5000000000000007, w: 0.5}
  - id: 5
    family: tag36h11
    size: 0.14
    position: {x: 0.0, y: 0.10000000000000009, z: 0.25}
    quaternion: {x: 0.5000000000000003, y: 0.5000000000000003, z: 0.5000000000000007, w: 0.5}
  - id: 6
    family: tag36h11
    size: 0.14
    position: {x: 0.859, y: 0.0, z: 0.25}
    quaternion: {x: -2.2688366227134765e-18, y: 0.7071067811865476, z: 0.707106781186547, w: -9.903719807125975e-17}
  - id: 7
    family: tag36h11
    size: 0.14
    position: {x: 1.625, y: 0.0, z: 0.25}
    quaternion: {x: -2.2688366227134765e-18, y: 0.7071067811865476, z: 0.707106781186547, w: -9.903719807125975e-17}
  - id: 8
    family: tag36h11
    size: 0.14
    position: {x: 2.0, y: 0.675, z: 0.25}
    quaternion: {x: 0.5000000000000003, y: -0.5000000000000003, z: -0.5000000000000007, w: 0.5}
