# The paper's richly textured scenario: a stone church (~36 x 28 x 30 m) with nave,
# transept, buttresses, a tower with a spire, pitched tile roofs and non-repeating
# procedural masonry (docs/simulator.md).
name: church
generator:
  type: church
  seed: 1
  texel_m: 0.025   # facade texture resolution
  detail: 1.0      # fine-grain contrast multiplier
ground:
  texture: procedural
  size_m: 160
  tile_m: 16
  texel_m: 0.02
  contrast: 0.25
bounding_box:
  min: [-32, -28, 0]
  max: [32, 28, 36]
start_pose:
  position: [4, -26, 2]
  yaw_deg: 90
