# spot-vapor default configuration. Every key is optional; missing keys take the documented defaults
# of the dataclasses in spot_vapor/config/ (they are these values). Unknown keys are errors.
seed: 0
sim:                            # docs/simulator.md; all keys in spot_vapor/config/sim.py
  physics_hz: 240               # >= 240; the locomotion controller runs at 120 Hz
  locomotion:                   # Spot's mobility-command limits
    max_vx: 1.0
    max_vy: 0.6
    max_wz: 1.2
    max_command_duration_s: 5.0 # longer commands raise BackendError
  drive:
    max_force_n: 300.0          # base drive push limit (N, and N·m of yaw) ...
    max_power_w: 260.0          # ... falling as P / speed: what vegetation has to beat
  power:                        # battery current model, calibrated: stand 4.3 A, walk 0.5-1 m/s 6.7-7.4 A
    idle_current_a: 4.3
    walking_power_w: 66.0
perception:                     # docs/perception.md
  map_size: 40                  # n (even); robot at cell (n/2, n/2)
  cell_size_m: 0.25             # beta
  goal_weight: 100.0            # alpha_g (eq. 6): 100 at d_tot from the goal
  intensity_full_scale: 150000.0  # eq. 4 sum(i)/beta^2 that reads 100 (16 x 900 rays)
  intensity_reference_azimuth_step_deg: 0.4  # the step that scale is for; scans report theirs (docs/perception.md)
  intensity_map: mean           # mean return intensity per cell (not in the paper; sum = eq. 4); docs/perception.md
  height_full_scale_m: 2.0      # eq. 5 height (m above ground) that reads 100
  ground_z_m: -0.50             # body-frame z of the ground (minus standing height)
  stability_window: 20          # S_p window, ticks
  stability_model_path: ""      # "" = shipped spot_vapor/data/stability_pca.json
  memory:                       # terrain memory, odom frame (perception/memory.py, docs/perception.md)
    enabled: true
    margin_m: 8.0               # covers the start-goal box grown by this ...
    max_size_m: 60.0            # ... at most this long per side, however far the goal
    low_min_m: 0.03             # bright returns this high above the ground ...
    low_max_m: 0.35             # ... up to this are remembered as solid (fallen branches)
    solid_intensity: 0.72       # x i_m: a bright return; also the elevated mean of a trunk cell
    min_solid_hits: 2
    dense_intensity: 0.42       # x i_m: elevated mean of bushes and vines (grass ~0.25)
    shadow_m: 1.0               # unseen cells this far behind a dense return count as dense
control:                        # docs/control.md
  rate_hz: 10                   # control loop, Hz (10..20)
  command_duration_s: 0.5       # each velocity command expires after this (robot stops if we die)
  goal_tolerance_m: 1.0         # without a world (real robot); a world's goal.tolerance wins
  time_limit_s: 120             # without a world (real robot); a world's time_limit_s wins
  entrapment_window_s: 2.0      # entrapped: < 10% of the commanded speed for this long
  decision_period_s: 0.5        # a decision is held this long (one dataset transition); 0 = every tick
  limits:                       # V_s
    vx_min: -0.6
    vx_max: 0.7
    vy_max: 0.5
    wz_max: 0.7
  window:                       # V_r and the candidate grid
    linear_accel: 1.0           # m/s^2
    angular_accel: 3.2          # rad/s^2
    dt_s: 0.5
    samples_vx: 9
    samples_vy: 9
    samples_wz: 11
  context:                      # eq. 11 holonomic switch
    gamma: 0.95                 # |S_p| threshold (python -m spot_vapor.control.calibration)
    radius_m: 1.5               # A_2
    intensity_low: 0.5          # x i_m
    intensity_high: 0.75        # x i_m
    min_fraction: 0.5           # of A_2 cells with returns inside the band
    min_cells: 3
    min_dwell_s: 1.0            # hysteresis
    no_intensity: stability     # no intensity in the scan: decide on S_p alone (or: nonholonomic)
  admissible:                   # V_a: drop candidates that reach a solid before Spot can stop (docs/control.md)
    enabled: true
    solid_intensity: 0.75       # x i_m: mean return intensity of a solid cell (above eq. 11's vegetation band)
    footprint_circles: 3        # circles along body x, centres -0.35..+0.35 m, radius 0.28 m
    footprint_half_length_m: 0.35
    footprint_radius_m: 0.28
  route:                        # sub-goals from a grid search over the terrain memory (control/route.py)
    enabled: true
    lookahead_m: 4.0            # the sub-goal: the farthest point in sight up to this far along the route ...
    min_lookahead_m: 1.0        # ... and at least this far
    subgoal_distance_m: 4.0     # a nearer sub-goal moves out on its bearing, as far as in sight, up to this
    replan_period_s: 1.0
    blocked_cost: 60.0          # cost per metre near a solid (trunks, walls, rocks, the geofence) and where stuck;
                                # no cost for any kind of vegetation: that is the critic's to judge
    clearance_m: 0.45
    hysteresis: 0.2             # the last route is this much cheaper at the next replan
  recovery:                     # when stuck: mark the spot, back away (control/recovery.py)
    enabled: true
    stuck_window_s: 3.0         # moved < stuck_fraction of the commanded motion over this long
    stuck_fraction: 0.25
    backup_speed_m_s: 0.3
    backup_s: 1.5
    mark_depth_m: 0.6           # strip ahead of the body remembered as dense
  safety:
    max_state_age_s: 0.5
    max_scan_age_s: 0.5
  dwa:                          # classical DWA baseline (BARN weights)
    horizon_s: 2.0
    sim_rate_hz: 20.0
    heading_weight: 0.75
    clearance_weight: 1.0
    speed_weight: 0.1
    obstacle_height_m: 0.35     # 2D-LiDAR view: taller cells are obstacles (tall grass too)
    robot_radius_m: 0.55
    clearance_max_m: 3.0
    mode: nonholonomic
learning:
  gamma: 0.97                   # per transition (0.5 s: dataset.ticks_per_transition ticks)
  batch_size: 256
  # Networks after Fig. 4 (conv trunk fixed, see spot_vapor/models/networks.py); docs/learning.md.
  network:
    proprio_hidden: [64, 128]    # S_p branch 2 -> 64 -> 128
    action_hidden: [64, 64]      # critic action branch
    head_hidden: [256, 128]      # after concatenating the branches
    goal_relative: true          # goal channel minus its value at the robot, x goal_contrast (inside the net)
    goal_contrast: 3.0
    action_path: true            # critic reads the maps along each action's path (not in the paper; docs/learning.md)
  cql:                           # CQL-SAC (CORL cql.py)
    cql_alpha: 1.0               # conservative weight (docs/learning.md: why not 5..10 here; or cql_lagrange: true)
    cql_n_actions: 10            # random / policy / next-policy actions per state
    tau: 0.005
  iql:
    expectile: 0.7
    beta: 3.0
  bc:
    loss: mse                    # mse | gaussian
  train:                         # `spot-vapor train`; flags override
    updates: 100000
    checkpoint_every: 1000
    log_every: 50
    threads: 2
    device: cpu                  # cpu | cuda
    terminal_fraction: 0.0       # share of each batch drawn from terminal transitions (docs/learning.md)
    terminal_kind: any           # ... any of them, or only those ending in a collision (collision)
    precision: float32           # float32 | bfloat16 (autocast: 1.25x faster with AVX-512, 10x slower on AVX2 only; docs/learning.md)
  # Data collection in simulation (`spot-vapor collect`), see docs/data.md.
  collect:
    command_rate_hz: 10          # one command and one log record per tick
    command_duration_s: 0.5      # Spot-style expiring command
    flush_interval_s: 1.0        # raw log flushed about once per second of log time
    driver: wander               # wander (random teleoperator) | operator (skilled, plans through the world)
    operator:                    # `--driver operator` (collection/operator.py, docs/data.md)
      clearance_m: 0.6           # solids grown by this on the 0.2 m cost grid
      bush_cost: 12.0            # extra cost per metre over open ground (1)
      vine_cost: 4.0
      grass_cost: 0.3
      cruise_vx: 0.55
      noise_sigma: [0.12, 0.1, 0.25]   # OU noise on vx, vy, wz per sqrt(s)
      explore_rate_per_s: 0.03   # random-command spells (up to explore_s = 3 s)
      near_miss_rate_per_s: 0.0  # near misses at trunks, off (`collect --near-misses RATE`, docs/data.md)
    wander:                      # the teleoperator-like command generator
      cruise_vx: 0.45            # m/s, OU mean forward speed
      seek_fraction: 0.6         # phases spent heading to a random waypoint
      route_fraction: 0.6        # waypoints near the world's start-goal route (its vegetation)
      stuck_window_s: 3.0        # moved < stuck_fraction of the commanded distance over this long ->
      stuck_fraction: 0.25       # back up / step sideways without turning
      recovery_s: 2.0
  # Goal relabelling (`spot-vapor dataset`): goals 8-20 m (straight line) further along the same run.
  dataset:
    episodes_per_run: 40
    goal_min_m: 8.0
    goal_max_m: 20.0
    max_episode_ticks: 1200
    ticks_per_transition: 5      # s -> s' spans 0.5 s: the planner's dt and command duration
    action_scale: null           # null: from control.limits -> (0.7 m/s, 0.5 m/s, 0.7 rad/s)
    on_bad_log: skip             # skip (warn, count, list) or error
    standing_fraction: 0.0       # standing-still transitions (s' = s, a = 0) per driven one (docs/data.md)
  # Eqs. 7-10, scaled so rewards stay O(0.1)-O(10) per step.
  rewards:
    beta1: 1.0                   # r_goal
    beta2: 1.0                   # r_veg
    beta3: 1.0                   # r_energy
    lambda1: 0.01                # r_goal = lambda1 d_tot / d_g while d_g > d_th ...
    lambda2: 40.0                # ... and lambda2 once within d_th (above the value of hovering near the goal)
    d_th_m: 1.0
    veg_radii_m: [0.5, 1.5, 2.5]
    eta: [0.01, 0.00625, 0.003125]  # eta1 > eta2 > eta3, on C_i in [0, 100]; priced so crossing dense vines
                                 # to a goal pays and a bush detour still wins (docs/data.md)
    epsilon: 0.01                # r_energy = -epsilon I_b (A)
    progress_weight: 10.0        # not in the paper: + kappa (d_g(t) - d_g(t+1)), potential-based shaping (0 = the paper)
    collision_penalty: 150.0     # not in the paper: subtracted on a collision terminal (0 = the paper)
