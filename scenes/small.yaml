# A small, fast scene for tests: a 6 x 4 x 5 m textured house.
name: small
generator:
  type: small
  seed: 1
  texel_m: 0.03
ground:
  texture: procedural
  size_m: 60
  tile_m: 8
  texel_m: 0.03
  contrast: 0.25
bounding_box:
  min: [-8, -8, 0]
  max: [8, 8, 7]
start_pose:
  position: [0, -6, 1.5]
  yaw_deg: 90
