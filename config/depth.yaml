# depth_node parameters (docs/depth.md). Every value is checked at start-up; a wrong one
# stops the node with the field's name. Omitted values keep the defaults shown here.
num_sources: 10            # N of PAPER.md section V.E
wait_keyframes: 5          # keyframes after a reference before it is processed
max_pending: 10            # more waiting references: the oldest is processed at once
max_keyframes: 200         # keyframe images kept as sources
min_depth_m: 0.5           # depth prior (scene bounds)
max_depth_m: 80.0
min_baseline_m: 0.05       # sources closer to the reference are skipped (counted)
min_overlap: 0.05          # sources seeing less of the reference are skipped (counted)
target_match_dist_m: 1.5   # a planner view target belongs to a keyframe this close ...
target_match_angle_deg: 20.0  # ... and this well aligned
sources_near_first: true   # filter updates by increasing baseline: short segments first
scene_sources:             # no view target: sources ranked by f_src (Eq. 5) over the scene points
  memory_refs: 0           # the reference sees, from the last N depth maps (0: covisibility only);
  grid_cols: 8             # one point per cell of an 8 x 6 grid over the reference (the nearest:
  grid_rows: 6             # points behind what this view sees there are occluded)
  min_cells: 4             # fewer cells with a point: the keyframes' covisibility
  sample_px: 16            # a depth map's points kept every 16 px (about 1400 of a 752x480 map)
cloud_stride_px: 4         # depth/cloud subsampling
filter:
  patch_half_px: 2         # 5x5 ZNCC
  k_sigma: 2.5
  min_zncc: 0.8
  theta_inlier: 0.6
  theta_outlier: 0.3
  theta_var_m2: 0.04       # also the variance of interpolated pixels (w_const = 0.8)
  a0: 5.0
  b0: 5.0
  num_threads: 2
tv:
  enabled: true
  iterations: 25
  num_threads: 2           # row bands iterated in parallel (same result for any number)
post:
  interpolate: true
  planar_check: true
  grid_cell_px: 8
  max_edge_m: 6.0
  plane_thr_m: 0.05
  plane_thr_rel: 0.03
  min_planarity: 0.95      # the paper's f_pl threshold
  sigma_max_m: 1.0
heuristics:
  alpha0_deg: 15.0         # Eq. 2
  sigma_prx_deg: 10.0
  sigma_foc_deg: 20.0      # Eq. 4
