# planner_node parameters. Every value is checked at start-up; a wrong one stops the node
# with its name. The exploration box: ~bounding_box/{min,max}, or a scene YAML loaded under
# ~scene (mission.launch does that). mission.launch also loads config/volumetric.yaml under
# ~map, so that the planner decodes octomap/binary with the volumetric node's settings.
mode: circular             # circular (the paper's Circular baseline) | ours (the paper's planner)
                           # | nbv | subcov (the paper's explore-then-exploit baselines, below)
start_delay_s: 2.0         # sim s after the first slam/pose before the first command
goal_tolerance_m: 0.6      # done within this of the last waypoint
progress_window_m: 2.5
status_rate_hz: 1.0
circular:
  margin_m: 4.0            # rings keep this far inside the bounding box sides
  height_fractions: [0.25, 0.6]  # ring heights, fractions of the box height
  squareness: 4.0          # superellipse exponent (2: ellipse)
  spacing_m: 2.0           # waypoint spacing along a ring
# The paper's planner, part 1: frontier coverage by GTSP and the online loop (docs/planner.md).
ours:
  camera:                  # the rig's left camera (mission.launch sets the image size)
    width_px: 752
    height_px: 480
    hfov_deg: 90.0
    pitch_down_deg: 5.0    # DESIGN.md: 5 degrees down
    range_m: 20.0          # = the volumetric map's max_range_m: farther is not mapped
    border_px: 8.0
  clearance:
    radius_m: 0.7          # rotor tips 0.32 m (URDF) + 0.38 m (about two 0.2 m voxels) for tracking error
    min_altitude_m: 1.0    # above the box floor (the ground)
  sampling:                # views of a frontier cluster (PAPER.md V.A, GlobalSampling)
    min_distance_m: 6.0    # horizontal distance to the cluster centroid: at 6 m the camera's
                           # 65 degree vertical view spans 8 m of wall; closer views see a strip
    near_distance_m: 3.0   # ... and at 3-6 m when no cluster has a view at 6-18 m (a small
                           # building in a small box)
    max_distance_m: 18.0   # the sensing range (20 m) less 2 m: each ray-cast frontier voxel is
                           # checked against the range itself (countSeen)
    height_spread_m: 3.0   # +- around the centroid's height
    look_down_min_deg: 20.0  # a cluster with its unknown below it (a roof's frontier, known from
                           # beside) gets views above it instead, seeing it 20 degrees or more
                           # below the horizon (at most 70 degrees of incidence on the roof,
                           # where MVS still matches; at its own height it sees the roof edge-on
                           # and its frontier re-forms), up to the image's lowest rows. 0: off
    cone_half_angle_deg: 70.0  # most candidates on the side the frontier faces away from
    cone_share: 0.75
    candidates_per_cluster: 30
    min_seen_fraction: 0.3 # a view sees more than this share of its cluster
    max_views_per_cluster: 4
    max_checked_voxels: 24 # frontier voxels ray cast per candidate
  paths:                   # OMPL RRT-Connect in the box, map as validity checker
    start_relax_radius_m: 2.5  # around the vehicle only occupied space blocks: above and below a
                               # camera of +-32 degrees vertical view, the first 2 m stay unknown
    vehicle_radius_m: 0.4      # there, occupied voxels within the rotor tips (0.32 m) + a little block
    check_step_m: 0.2      # = the map's resolution
    planning_time_s: 0.08
    waypoint_spacing_m: 1.0
  motion:                  # the paper's limits; travel times use the simulator's 4-D metric
    max_speed_m_s: 0.5
    max_yaw_rate_rad_s: 0.25
  cluster_extent_m: 8.0    # frontier clusters for planning: no wider than this (the volumetric
                           # node draws 4 m ones); 8 m is what one view at 9 m covers
  min_cluster_voxels: 30   # smaller frontier clusters are ignored (1.2 m^2 of frontier)
  surface_distance_m: 0.6  # surface frontiers (PAPER.md [23]): a cluster counts if >= min_surface_voxels
  min_surface_voxels: 3    # of its voxels have an occupied voxel within 0.6 m (3 voxels): the edge
                           # of a seen surface or its shadow; frontier in empty air far from every
                           # surface cannot hide the structure, which stands on the seen ground
                           # (0 m: every frontier counts, the whole box is explored)
  ground_band_m: 0.4       # occupied voxels this close to the box floor are the ground, not a surface
                           # of the structure (2 voxels: the ground's own noise); a frontier beside
                           # nothing but the ground is unresolved far ground, which cannot hide the
                           # structure standing on it (counts until something above it is mapped)
  gtsp_iterations: 150     # GTSP per global step: this many LNS iterations, so that the tour does
                           # not depend on the machine's load (a 50 ms budget ran a median of 34
                           # iterations, often none, with other work on the same 2 cores)
  gtsp_time_s: 0.5         # the GTSP's deadline, a safety only (300 iterations on 75 clusters took
                           # 0.4 s on a machine loaded 5 times over)
  max_path_attempts: 4     # tour views tried in order for a collision-free path
  max_shared_views: 4      # a view also joins (at most this many) sets of other clusters it sees
                           # (> min_seen_fraction): one stop can cover neighbouring clusters
  shared_checked_voxels: 12  # frontier voxels ray cast per (view, other cluster) pair
  gain_points: 400         # views ranked by how many of this sample of the whole frontier they
                           # see (then by their own cluster's share): of the views covering a
                           # cluster, those that resolve the most besides (0: own share only)
  visit_radius_m: 2.0      # a region reached max_visits times and still frontier is given up
  max_visits: 2
  max_observations: 3      # a frontier voxel in view from 3 distinct configurations and still
                           # frontier is exhausted (MVS gives no depth on the sky)
  observe_min_move_m: 1.0  # configurations count as distinct this far apart ...
  observe_min_turn_deg: 30.0  # ... or turned this much
  theta_time_s: 10.0       # re-plan the path to q_NBV after this much flight (PAPER.md theta_time)
  reach_tolerance_m: 0.6
  reach_tolerance_yaw_deg: 20.0
  seen_share: 0.3          # the target cluster counts as seen below this share still frontier
  fixate_legs: false       # true: the legs to q_NBV face its cluster as they fly (parallax on the
                           # target for MVS); false: the yaw turns from the start's to the view's
                           # in proportion to the distance. Measured worse with REMODE on both
                           # scenes (docs/mission.md, session 15): the camera kept on one target
                           # maps less around the leg and exhausts its frontier sooner
  seed: 1
  num_threads: 2           # cluster tests and view sampling (the plan does not depend on it)
  loop_period_s: 0.5       # sim s between checks of the loop
  map_period_s: 1.0        # decode octomap/binary at most this often (sim s)
  max_map_wait_s: 15.0     # at a reached view, wait up to this for the map to hold a depth map taken
                           # there: REMODE publishes a reference after 5 later keyframes (5 s at
                           # a keyframe a second) plus its filter time; planning on the map of the
                           # moment sends the vehicle back to what it has just looked at
  view_pass_m: 2.0         # meanwhile, fly 2 m sideways at the view's heading (toward the next view
                           # of the tour; 4 s at 0.5 m/s, 4 keyframes): they are the view's
                           # depth filter's sources, and a hold gives them no baseline (sources
                           # nearer than 0.05 m are skipped); 2 m is the baselines' capture pass,
                           # 11 degrees of parallax at a 10 m working distance. 0: hold still
  fly_on_while_waiting: true  # and then on toward the tour's next view, instead of hovering until
                           # the map holds the view's depth (5-15 s a view with REMODE: 10 of
                           # the 26 minutes of the church flight of 2026-12-22); the global
                           # step still waits for the map, and plans from where the vehicle is
  initial_turn_steps: 4     # the look-around first: the 4 sides of a square (0: none), each
  initial_circle_radius_m: 2.0  # flown sideways looking out (corners 2 m from the start): MVS
                                # needs a baseline across the view, of about a tenth of the
                                # depth (2.8 m per side against the 20 m sensing range); a turn
                                # on the spot gives none (and within the 2.5 m around the
                                # vehicle only occupied space blocks)
  min_explored_fraction: 0.01   # "nothing left" below this known share of the box: look again
  max_look_arounds: 3           # ... at most this often in all, then failed
  return_home: false       # when done: false hovers, true flies back to the start
  done_confirmations: 2    # consecutive "nothing left" steps before done
  # Part 2 (PAPER.md V.B-V.D, docs/planner.md): on the way to q_NBV, every theta_time, an
  # inspection path through reference views of the low-confidence surfaces, refined for MVS.
  inspection:
    enabled: true          # false: part 1 only (exploration), the ablation of docs/mission.md
    min_distance_m: 3.0    # working distance of a reference view from its target: nearer than the
    max_distance_m: 8.0    # global views, the MVS depth error grows with the distance squared
    max_incidence_deg: 60.0  # the inverted frustum: views within 60 deg of the target's normal
    candidates_per_target: 32
    max_views_per_target: 4
    gamma: 1.3             # PAPER.md V.C: a view whose detour q_curr -> view -> q_NBV exceeds 1.3 x
                           # the direct distance is rejected
    max_targets: 6         # at most this many targets per local path, the least confident first
    gtsp_iterations: 100
    gtsp_time_s: 0.1
    pass_tolerance_m: 1.0  # a reference view counts as flown through this close
    visit_radius_m: 1.5    # a target this close to an inspected one's position ...
    max_visits: 1          # ... after this many inspections is given up on
  surface:                 # the tentative surface (V.B), rebuilt in a background thread
    period_s: 10.0         # sim s between rebuilds (theta_time)
    downsample_voxel_m: 0.3
    poisson_cell_m: 0.5    # a 1-2 m patch spans 2-4 Poisson cells; a 1 m hole is closed
    max_poisson_depth: 7
    poisson_tiles: 1       # slabs meshed one after another (PCL's Poisson is not thread-safe)
    trim_distance_m: 0.75
    sample_spacing_m: 0.25
    neighbour_radius_m: 0.25
    cluster_radius_m: 1.0  # patches of about 2 m, the footprint of one view at working distance
    cluster_normal_deg: 45.0
    min_cluster_points: 4
    theta_thr_conf: 3.0    # theta_thr-conf: a patch below the weight of about three fused depth
                           # maps (each adds sigma_max - sigma, 0.8-1.0) is a target
    min_surfels: 50
  trajectory:              # CMA-ES on each segment between reference views (V.D, Eqs. 6-7)
    optimize: true         # false: the joined inspection path (the ablation without CMA-ES)
    control_points: 2      # free (x, y, z, yaw) points per segment
    sample_interval_s: 1.0 # the q_i of Eq. 7: one per keyframe (10 frames at 10 Hz)
    gamma_prime: 1.5       # B_s = gamma' TIME(shortest segment)
    search_radius_m: 3.0
    max_evaluations: 300
    time_budget_s: 0.25
    occlusion: true
    occlusion_margin_m: 0.4
    alpha0_deg: 15.0       # Eq. 2 (the paper: 15 degrees), as config/depth.yaml
    sigma_prx_deg: 10.0
    sigma_foc_deg: 20.0    # Eq. 4
# The paper's explore-then-exploit baselines (PAPER.md VI, issue 12, docs/planner.md):
# `circular:` above is their initial scan, flown with the camera pitched 20 degrees down as the
# paper did (scripts/mission sets the simulator's rig and ours/camera/pitch_down_deg alike);
# then `nbv` flies next best views one at a time on the updated model, `subcov` one budgeted
# coverage tour of the coarse model. They share ours/camera, ours/clearance, ours/paths,
# ours/motion, ours/surface (the tentative surface is their model), ours/max_map_wait_s and
# ours/max_path_attempts.
baselines:
  sample_spacing_m: 1.0    # the model's surface samples, one per 1 m cell (1 m^2 each): a view
                           # at working distance covers tens of them
  capture_length_m: 2.0    # each view is captured as a 2 m sideways pass at its heading, centred
                           # on it (4 s at 0.5 m/s): MVS needs a baseline across the view, which
                           # a hover gives none of (the same argument as ours' look-around)
  leg_timeout_factor: 2.0  # a leg not done within 2 x its travel time + 30 s is given up
  leg_timeout_margin_s: 30.0
  candidates:              # views on horizontal planes above and around the model (Huang et al.)
    grid_spacing_m: 3.0    # 3 m grid: a quarter of a view's footprint at 6 m
    plane_spacing_m: 3.0
    above_model_m: 6.0     # planes up to 6 m over the model's top (the roofs seen from above)
    min_distance_m: 3.0    # a sample is seen 3-14 m away: nearer, a view covers a strip; farther,
    max_distance_m: 14.0   # REMODE's depth error at 0.1 m of keyframe baseline per metre exceeds 0.1 m
    max_incidence_deg: 70.0  # a grazing view gives MVS nothing
    yaw_steps: 8           # headings per position, 45 degrees apart (the camera sees 90)
    min_seen_samples: 3
nbv:                       # Huang et al. (ICRA 2018), the paper's [5]
  good_min_distance_m: 5.0 # full weight at 5-10 m (a pixel 7-13 mm), falling to 0 at 3 and 14 m
  good_max_distance_m: 10.0
  min_overlap: 0.3         # >= 30 % of what a view sees was in view of a past pose (MVS sources)
  min_score_m2: 2.0        # stop below 2 m^2 of poorly reconstructed surface seen face-on
  visited_radius_m: 2.0    # a view within 2 m and 45 degrees of a flown one is not chosen again
  visited_yaw_deg: 45.0
  max_looks: 3             # a poor sample seen by 3 flown views stops counting (MVS did not
                           # converge there from such views; as ours' max_observations)
  max_iterations: 30       # Huang et al. stop after a few views; the score threshold is the stop,
                           # the cap only bounds the flight (a view is about a minute: path,
                           # capture and the model's rebuild)
subcov:                    # Roberts et al. (ICCV 2017), the paper's [9]
  budget_s: 900.0          # travel budget of the coverage tour, captures included; tuned per scene
                           # as the paper did (scripts/mission --subcov-budget-s; docs/mission.md)
  bins: 32                 # viewing-direction bins per surface sample's hemisphere
  disc_deg: 25.0           # a view covers the bins within 25 degrees of its direction
  min_gain_share: 0.02     # greedy views below 2 % of the best gain get no reward
  max_views: 400           # views in the orienteering problem
  rounds: 2                # additive-approximation rounds (the 2nd orders the 1st tour first)
  gtsp_iterations: 200     # re-ordering of the budgeted tour
