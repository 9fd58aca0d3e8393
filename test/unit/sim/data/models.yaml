# Model files through assimp (assimp-testmodels): a COLLADA duck with a TGA texture and an
# OBJ spider with JPEG textures, both y-up, on a procedural ground.
name: models
ground: {texture: procedural, size_m: 40, tile_m: 8, texel_m: 0.03}
bounding_box: {min: [-10, -10, 0], max: [10, 10, 8]}
start_pose: {position: [1, -4, 1.2], yaw_deg: 90}
meshes:
  - {file: /usr/share/assimp/models/Collada/duck.dae, y_up: true}
  - {file: /usr/share/assimp/models/OBJ/spider.obj, scale: 0.02, position: [3, 0, 0.9], y_up: true}
