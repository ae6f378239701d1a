# CAVER run configuration: every key and its default. A user's --config FILE is merged over this
# file and `--set section.key=value` overrides single keys. Unknown keys are errors.
# A run's resolved config is recorded in its store (attribute `config`).

audio:
  sample_rate: 44100            # Hz: the microphone rate of the paper's robot
  pre_peak_s: 0.010             # clip window before the peak magnitude (paper: 10 ms)
  post_peak_s: 0.100            # clip window after the peak (paper: 100 ms)
  mcep_sample_rate: 22050       # Hz: clips are resampled to this before WORLD analysis
  frame_period_ms: 5.0          # WORLD frame period
  fft_size: 512                 # WORLD FFT size
  mcep_order: 13                # mel-cepstrum order: 14 coefficients c0..c13 per frame
  mcep_alpha: 0.65              # all-pass constant of the mel warping
  mcd_include_c0: false         # c0 is energy; clips are amplitude-normalised, MCD measures timbre
  noise_floor_dbfs: null        # background RMS, dBFS; null = estimate per recording (its quietest 5 %)
  threshold_db: 6.0             # a strike's peak 2.5 ms power must exceed the floor by this (dB):
                                # finds strikes from 10 dB SNR, never fires on broadband noise
  min_strike_separation_s: 0.05 # strikes closer than this merge (tool bounces); 80 ms apart separate
  calibration: null             # calibration.yaml from `caver calibrate`: its levels replace noise_floor_dbfs, threshold_db

vision:
  backbone: mobilenet_v2        # mobilenet_v2 | resnet18 | resnet50 (ImageNet weights) | random (seeded, tests)
  weights: null                 # a torchvision state-dict file for the backbone; null = its known locations
  device: cpu                   # cpu | cuda
  threads: 0                    # torch CPU threads; 0 = one per core available to this process
  input_size: 112               # pixels: object/part crops are resampled to this square (objects span fewer
                                # pixels in a 320x240 capture: 224 cost 6x more for nothing)
  dense_size: 640               # pixels: long side of the full image fed to the backbone for mask embeddings
  patch_input_size: 32          # pixels: local patches are resampled to this square (a 3 cm patch spans ~9 px)
  patch_size_m: 0.03            # side of the local patch around the interaction point, metres
  crop_margin: 0.1              # context added around an object/part box, fraction of its side, each side
  candidates_per_object: 40     # candidate interaction points sampled per object and capture
  edge_margin_px: 2             # candidates keep this far from mask edges (normals there mix surfaces)
  max_view_angle_deg: 80.0      # reject normals more grazing than this to the camera ray
  voxel_size_m: 0.005           # point cloud down-sampling
  normal_radius_m: 0.015        # neighbourhood for surface normals
  normal_max_nn: 30
  table_plane_distance_m: 0.005 # RANSAC inlier distance for removing the table plane
  table_max_tilt_deg: 15.0      # the table plane is the largest plane within this angle of world +z
  table_ransac_iterations: 300
  segmenter: sim                # sim (the simulator's segmentation image) | masks (PNG files)
  mask_dir: null                # folder of masks for the `masks` segmenter (layout: vision/segment.py)
  mask_max_rgb_difference: 12.0 # masks apply to a capture whose image differs this little (mean |diff|, 0-255)

memory:
  weights: null                 # weights.yaml from `caver fit-weights` (overrides the store's); null = the
                                # store's recorded weights, else uniform
  normalisation: median         # median: each component divided by its median pairwise distance | none
  k: 1                          # neighbours for vision -> audio prediction
  weighting: uniform            # uniform | distance: how k > 1 neighbours' MCEPs are averaged
  backend: numpy                # numpy (exact) | faiss (extra `faiss`: approximate search, exact re-ranking)
  faiss_index: HNSW32           # a FAISS index_factory string (Flat = exhaustive)
  faiss_rerank: 64              # FAISS neighbours re-ranked under the exact distance d_v

exploration:
  strategy: curious             # curious | random | cycling
  budget_per_scene: 20          # successful samples per scene
  max_attempts_per_sample: 10   # failed attempts in a row before the loop gives up on a scene
  annotate: oracle              # material labels: oracle (simulation) | none (label later)

motion:
  standoff_m: 0.04              # tool tip distance from the surface before the strike
  rolls: 8                      # rolls about the tool axis tried per IK solution
  max_tilt_towards_robot_deg: 30.0 # a tool tilted more than this from straight down...
  max_back_heading_deg: 30.0    # ...may head at most 90 + this degrees away from "outwards from the robot"
  max_normal_angle_deg: 100.0   # reject candidates whose tool axis (the inward normal) is further than this from straight down
  ik_seeds: 8                   # IK starts: the current configuration, home, then random ones
  ik_tolerance_m: 0.0005        # IK position tolerance of the tool tip
  ik_tolerance_rad: 0.002       # IK orientation tolerance
  ik_max_iterations: 200        # per IK start (a start that stops improving is abandoned sooner)
  planner: RRTConnect           # RRTConnect | RRT (OMPL)
  time_limit_s: 1.0             # OMPL planning time limit per plan
  validity_resolution: 0.003    # fraction of the joint space extent (13.4 rad on the Panda) between validity checks
  simplify_time_s: 0.2          # path simplification time limit
  octree_resolution_m: 0.01     # octree leaf size of the point-cloud collision map
  padding_m: 0.01               # robot-environment distance that already counts as a collision
  self_padding_m: 0.005         # link-link distance that already counts as a self-collision (hulls differ by ~2 mm between engines)
  clear_radius_m: 0.04          # the target's neighbourhood, cleared from the map for the final approach only
  approach_m: 0.04              # the final approach: the tool moves this far along its axis onto the stand-off
  path_check_step_rad: 0.01     # largest joint step of the returned path, every state of which is re-checked
  table_lower: [-0.25, -0.5, 0.0]   # the table as a box (world frame, metres): min corner
  table_upper: [1.25, 0.5, 0.625]   # max corner (its top is the support surface)
  table_margin_m: 0.01          # points less than this above the table top are the table, not obstacles
  self_filter_m: 0.03           # points this close to the robot at capture time are the robot itself
  occlusion_fill_m: 0.15        # unseen space this deep behind every observed point counts as occupied

robot:
  type: sim                     # sim | any adapter registered under the `caver.robots` entry points
  options: {}                   # adapter-specific options, validated by the adapter
  faults:                       # injected fault probabilities (tests, reliability studies)
    motion: 0.0
    missed_strike: 0.0
    mic_dropout: 0.0

camera:
  width: 320
  height: 240
  fov_deg: 55.0                 # vertical field of view
  position: [0.98, 0.0, 1.30]   # world frame, metres: across the table, facing the robot
  target: [0.50, 0.0, 0.625]
  up: [0.0, 0.0, 1.0]
  near_m: 0.1
  far_m: 3.0
  depth_noise_m: 0.001          # std of the simulated depth noise

sim:
  microphone_position: [0.98, 0.12, 1.28]  # near the camera, as on the paper's robot
  microphone_directivity: 3.0   # directivity factor Q of the directional microphone (cardioid: 3)
  snr_db: 35.0                  # dB: a typical strike's RMS (tool on a ceramic mug, 1 m) over pink background noise
  room_rt60_s: 0.12             # s: reverberation time of the room's short diffuse tail
  room_volume_m3: 60.0          # m^3: with RT60 and Q sets the reverberant level (critical distance 2.2 m)
  distractor_rate_hz: 0.0       # background events (knocks, clatter, voices) per second, Poisson
  recording_s: 0.5              # microphone window of one strike
  tool_stroke_m: 0.06           # how far the spring-loaded rod travels past the stand-off

store:
  initial_capacity: 64          # rows allocated at first; the store doubles when full
  fsync: false                  # fsync at each commit (survives power loss, not only kill -9)

fit_weights:                    # `caver fit-weights`: per-component weights so d_v predicts MCD (paper 3.2)
  pairs: 20000                  # training pairs of the final fit and of each fold (a fold tests on pairs/folds)
  within_object_fraction: 0.5   # share of pairs whose two points lie on one object (the rest: two objects)
  split: objects                # what a fold holds out: objects (whole objects) | samples (single points)
  folds: 4                      # cross-validation folds of the held-out scores (each object held out once)
  views: 3                      # viewpoints per object: turns about the vertical, 360/views degrees apart
  points_per_view: 16           # hit points drawn per view among the visible vertices
  max_object_size_m: 0.5        # larger objects (ObjectFolder's furniture) do not fit the camera's view: skipped
  mesh_up_axis: z               # the meshes' up axis: z | y
  depth_tolerance_m: 0.003      # a vertex is visible when the rendered depth at its pixel is this close to its own
  render_s: 0.3                 # seconds of AudioNet sound synthesised per hit (the clip keeps 110 ms of it)
  contact_tolerance_m: 0.01     # ObjectFolder Real: a contact is seen where a visible vertex lies this close
