# volumetric_node parameters (docs/volumetric.md). Every value is checked at start-up; a
# wrong one stops the node with the field's name. Omitted values keep the defaults shown here.
resolution_m: 0.2          # leaf size; 16 M box voxels for the church box
prob_hit: 0.7              # OctoMap sensor model (its defaults)
prob_miss: 0.4
clamping_min: 0.1192
clamping_max: 0.971
occupancy_threshold: 0.5
max_range_m: 20.0          # rays cut here; farther points free the ray, no hit
pixel_stride: 1            # every pixel (34 ms per 752x480 depth map, docs/benchmarks.md)
free_no_depth_range_m: 0.0 # off: a NaN pixel is "not converged", not "nothing there"
free_fill:                 # a NaN pixel frees its ray up to the nearest depth within radius_deg
  radius_deg: 2.0          # (13 px at 752 x 480): MVS gaps inside textured surfaces and on the
                           # oblique ground; what stands in front shows its converged outline
  margin_m: 0.5            # stop this short of it: 2.5 sigma of a converged depth (0.2 m)
  below: true              # no depth in the window either (the sky): up to the next depth below
                           # it in the window's columns (what covers it stands on something)
body_radius_m: 0.3         # the voxels within this of the camera are set free after each depth map:
                           # the vehicle is there (rotor tips 0.32 m from the centre)
ray_block:                 # a ray stops at a surface several depth maps confirmed (hit dropped):
  probability: 0.8         # 2 hits net (0.7 -> 0.84), from two depth maps; MVS converges wrongly on
                           # repeated texture to depths metres behind walls, whose rays free the inside
  margin_m: 1.0            # ... unless it is this close to the ray's end (grazing incidence: a
                           # 0.2 m voxel layer spans 1 m of ray below 11 degrees)
# The exploration box comes from the scene: the launch files load scenes/<scene>.yaml into
# ~scene (~scene/bounding_box/min, max). bbox/min and bbox/max, if set, override it:
# bbox: {min: [-32.0, -28.0, 0.0], max: [32.0, 28.0, 36.0]}   # (the church's; no default)
frontiers:
  max_cluster_extent_m: 4.0  # region growing within 2 m of the seed
  min_cluster_voxels: 10     # smaller clusters are dropped as noise
world_frame: world
warn_period_s: 5.0
publish_occupied: true     # octomap/occupied, built only when subscribed
publish_frontiers: true    # octomap/frontiers, built only when subscribed
marker_alpha: 0.8
log_every_n: 20
reinit_clouds: 2           # after a loop closure, re-initialise from each of the next 2 surfel clouds
