# written by tagnav: map_from_tag of each tag (x right, y up, z out of the face)
tags:
  - id: 3
    family: tag36h11
    size: 0.16
    position: {x: 2.0, y: -1.3121766888896165, z: 0.34895182886575843}
    quaternion: {x: 0.5000000000000003, y: -0.5000000000000003, z: -0.5000000000000007, w: 0.5}
