# The paper's weakly textured scenario: a capitol (~50 x 46 x 30 m): a wide block with a
# rear wing, a portico with a colonnade and pediment, a drum and a dome; pale stucco with
# large uniform areas (docs/simulator.md).
name: capitol
generator:
  type: capitol
  seed: 1
  texel_m: 0.03
  contrast: 0.015  # brightness spread of the stucco
  segments: 48     # facets around the drum and dome
ground:
  texture: procedural
  size_m: 160
  tile_m: 16
  texel_m: 0.02
  contrast: 0.25
bounding_box:
  min: [-38, -36, 0]
  max: [38, 36, 36]
start_pose:
  position: [0, -34, 2]
  yaw_deg: 90
