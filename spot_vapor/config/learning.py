"""Offline-RL configuration (section ``learning``): dataset, rewards, training."""

from __future__ import annotations

from dataclasses import dataclass, field

from spot_vapor.config.control import StuckCriterion
from spot_vapor.core.validation import at_least, non_negative, positive, within


ALGORITHMS = ("cql-sac", "iql", "bc")
ABLATIONS = ("none", "no-attention", "no-proprio")


@dataclass
class NetworkConfig:
    """Actor / critic / value network sizes (paper Fig. 4). The conv trunk is fixed by the paper: 3->8 (k3),
    CBAM, 8->8 (k5), CBAM, 8->4 (k5), 4->4 (k5, stride 2); see models/networks.py."""

    proprio_hidden: tuple[int, ...] = (64, 128)   # S_p branch 2 -> 64 -> 128
    action_hidden: tuple[int, ...] = (64, 64)     # critic action branch, "two linear layers" (Sec. III.D)
    head_hidden: tuple[int, ...] = (256, 128)     # layers after concatenating the branches
    cbam_reduction: int = 2                       # channel-attention MLP: C -> C / r -> C
    spatial_kernel: int = 7                       # spatial-attention conv kernel (CBAM paper: 7)
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    # Goal channel relative to the robot's own cell, times goal_contrast, inside the network (so training and
    # deployment see the same thing): C_g / 100 - C_g(centre) / 100. The paper's goal map varies by only
    # 100 / d_tot per metre (0.07 per metre of the [0, 1] input for a 15 m goal) on top of a large offset, which a
    # critic can ignore: Q then is the same whatever the goal's bearing. False = the paper's raw map (model files
    # without the key load that way: models/model_file.py NETWORK_KEYS_ADDED_LATER).
    goal_relative: bool = True
    goal_contrast: float = 3.0
    # Not in the paper: the critic's action branch also reads the (prepared) maps along the path each action would
    # drive, held for path_horizon_s, at path_points times, on the centre line and path_half_width_m to each side
    # (models/networks.py ActionPath). False = the paper's action branch on (vx, vy, wz) alone (and what model files
    # without the key mean: models/model_file.py NETWORK_KEYS_ADDED_LATER).
    action_path: bool = True
    path_horizon_s: float = 4.0                   # 2.4 m at 0.6 m/s: a trunk 2 m ahead is on the path
    path_points: int = 8
    path_half_width_m: float = 0.3

    def validate(self):
        problems = positive(self, "goal_contrast", "path_horizon_s") + non_negative(self, "path_half_width_m")
        problems += at_least(self, 1, "path_points")
        for name in ("proprio_hidden", "action_hidden", "head_hidden"):
            sizes = getattr(self, name)
            if not sizes or any(s < 1 for s in sizes):
                problems.append((name, "must be a non-empty list of positive layer sizes"))
        problems += at_least(self, 1, "cbam_reduction")
        if self.spatial_kernel < 1 or self.spatial_kernel % 2 == 0:
            problems.append(("spatial_kernel", "must be an odd integer >= 1"))
        if not self.log_std_min < self.log_std_max:
            problems.append(("log_std_min", "must be < log_std_max"))
        return problems


@dataclass
class CQLConfig:
    """CQL-SAC (Kumar et al. 2020; CORL's cql.py as the reference)."""

    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-4            # SAC entropy temperature, auto-tuned
    tau: float = 0.005                # soft target update rate
    target_entropy: float | None = None   # None: -action_dim
    # Weight of the conservative term. CORL uses 5-10 and they keep a critic from diverging, but here the critic
    # ranks the planner's candidates, whose reward-driven Q differences are O(1): at 5 the regulariser's own shape
    # (Q high near the wanderer's actions, ~20 lower at random ones, measured on the wanderer data) swamped them and the
    # critic ranked like behaviour cloning, "straight ahead at cruise speed". The wanderer covers the velocity box
    # broadly, so a weaker push is safe; watch q_random vs q_data in metrics.jsonl (docs/learning.md).
    cql_alpha: float = 1.0
    cql_n_actions: int = 10           # random / policy / next-policy samples per state
    cql_temp: float = 1.0
    cql_importance_sample: bool = True
    cql_lagrange: bool = False        # Lagrange variant: tune the weight to hold the gap at cql_target_action_gap
    cql_target_action_gap: float = 5.0
    backup_entropy: bool = False
    bc_steps: int = 0                 # actor trained by behaviour cloning for the first N updates (CORL option)

    def validate(self):
        problems = positive(self, "actor_lr", "critic_lr", "alpha_lr", "cql_temp")
        if not 0 < self.tau <= 1:
            problems.append(("tau", "must be in (0, 1]"))
        if self.cql_alpha < 0:
            problems.append(("cql_alpha", "must be >= 0 (0 is plain SAC)"))
        return problems + at_least(self, 1, "cql_n_actions") + non_negative(self, "bc_steps") + \
            positive(self, "cql_target_action_gap")


@dataclass
class IQLConfig:
    """Implicit Q-learning (Kostrikov et al. 2021)."""

    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    value_lr: float = 3e-4
    tau: float = 0.005
    expectile: float = 0.7
    beta: float = 3.0                 # inverse temperature of the advantage weights
    max_weight: float = 100.0
    value_hidden: tuple[int, ...] = (256, 128)   # the official baseline had a hidden size of 3

    def validate(self):
        problems = []
        if not 0 < self.expectile < 1:
            problems.append(("expectile", "must be in (0, 1)"))
        problems += positive(self, "actor_lr", "critic_lr", "value_lr", "beta", "max_weight")
        if not 0 < self.tau <= 1:
            problems.append(("tau", "must be in (0, 1]"))
        if not self.value_hidden or any(s < 8 for s in self.value_hidden):
            problems.append(("value_hidden", "must be a non-empty list of layer sizes >= 8"))
        return problems


@dataclass
class BCConfig:
    """Behaviour cloning on the dataset actions."""

    lr: float = 3e-4
    loss: str = "mse"                 # "mse" on the tanh mean, or "gaussian" log-likelihood

    def validate(self):
        problems = positive(self, "lr")
        if self.loss not in ("mse", "gaussian"):
            problems.append(("loss", "must be 'mse' or 'gaussian'"))
        return problems


PRECISIONS = ("float32", "bfloat16")
MAX_BATCH_SIZE = 65536     # two 3 x 40 x 40 float32 maps a transition: 1.3 GB of inputs alone
TERMINAL_KINDS = ("any", "collision")


@dataclass
class TrainConfig:
    """The trainer: how long, how often to checkpoint / log, where to run."""

    updates: int = 100_000
    checkpoint_every: int = 1000
    log_every: int = 50
    threads: int = 2                  # torch.set_num_threads
    device: str = "cpu"               # "cpu" or "cuda"; a flag, never a code change
    # Mirror half of each batch left-right (maps flipped across the body x axis, goals' y, actions' vy and wz
    # negated; S_p kept): vegetation has no handedness, so this doubles the data and takes away a critic's
    # arbitrary preference for one turning direction (a critic trained without it turned right whatever the goal
    # bearing).
    mirror_augment: bool = True
    # Share of each batch drawn from the terminal transitions (goal reached or collision). They carry the largest
    # rewards (+40, -150) but are ~1.5 % of a dataset: uniformly, a run of 2,000 updates shows each contact to the
    # critic about twice. 0 = uniform sampling.
    terminal_fraction: float = 0.0
    # Which terminal transitions that share is drawn from: "any" (goal reached or collision) or "collision" (done
    # with the goal not reached at s': contact with a solid), which shows the crashes without the goal arrivals.
    terminal_kind: str = "any"
    # "bfloat16": each update runs under torch.autocast (convolutions and matrix products in bfloat16, weights,
    # optimizer state and losses in float32). 1.25x faster on a CPU with AVX-512 bfloat16 kernels (docs/learning.md, Speed), 10x slower on one with
    # AVX2 only, more on a GPU; a model trained so is scored in float32 like any other. "float32": the default.
    precision: str = "float32"

    def validate(self):
        problems = at_least(self, 1, "updates", "checkpoint_every", "log_every", "threads") + \
            within(self, 0, 1, "terminal_fraction", bounds="[)")
        if self.device not in ("cpu", "cuda") and not self.device.startswith("cuda:"):
            problems.append(("device", "must be 'cpu', 'cuda' or 'cuda:N'"))
        if self.precision not in PRECISIONS:
            problems.append(("precision", f"must be one of {list(PRECISIONS)}"))
        if self.terminal_kind not in TERMINAL_KINDS:
            problems.append(("terminal_kind", f"must be one of {list(TERMINAL_KINDS)}"))
        return problems


# --- Data half: raw logs, collection, datasets, rewards (datasets/{rawlog,dataset,rewards}.py, collection/{wander,collect}.py) ---


@dataclass
class WanderConfig(StuckCriterion):
    """The teleoperator-like command generator (collection/wander.py). Velocities in m/s and rad/s, times in s.

    Commands follow an Ornstein-Uhlenbeck process (smooth random drift) that, part of the time, is pulled toward a
    random waypoint so the robot actually crosses grass, bushes and vines instead of dithering on the spot. When the
    robot is stuck (``stuck_window_s``, ``stuck_fraction``: StuckCriterion, config/control.py) the wanderer
    recovers (backs up or steps sideways) like an operator who feels the robot caught.
    """

    ou_theta: float = 0.8            # 1/s, mean reversion rate of the OU process
    ou_sigma: tuple[float, float, float] = (0.35, 0.3, 0.5)   # noise scale per axis (vx, vy, wz), units/sqrt(s)
    smoothing_s: float = 0.5         # time constant of the low-pass between the OU state and the command
    cruise_vx: float = 0.45          # m/s, the OU mean for vx when wandering (operators mostly walk forward)
    seek_fraction: float = 0.6       # fraction of phases spent goal-seeking toward a random waypoint
    route_fraction: float = 0.6      # fraction of waypoints drawn near the world's start-goal route (its vegetation)
    seek_gain: float = 1.2           # rad/s per rad of heading error while seeking
    waypoint_min_m: float = 4.0      # waypoints are drawn this far ...
    waypoint_max_m: float = 15.0     # ... to this far from the robot, inside the world bounds
    waypoint_reached_m: float = 1.0
    mode_mean_s: float = 8.0         # mean duration of a wander / seek phase (exponential)
    strafe_prob: float = 0.15        # probability of a strafing phase (vx small, vy large)
    recovery_s: float = 2.0          # duration of a recovery manoeuvre (back up or sideways)
    bounds_margin_m: float = 1.0     # head back inside the world when this close to its edge

    def validate(self):
        problems = super().validate() + positive(self, "ou_theta", "smoothing_s", "seek_gain", "waypoint_min_m",
                                                 "waypoint_reached_m", "mode_mean_s", "recovery_s")
        if any(s < 0 for s in self.ou_sigma):
            problems.append(("ou_sigma", "must be >= 0"))
        problems += non_negative(self, "cruise_vx")
        problems += within(self, 0, 1, "seek_fraction", "route_fraction", "strafe_prob")
        if self.waypoint_max_m < self.waypoint_min_m:
            problems.append(("waypoint_max_m", "must be >= waypoint_min_m"))
        return problems + non_negative(self, "bounds_margin_m")


@dataclass
class OperatorConfig(StuckCriterion):
    """The skilled teleoperator of `spot-vapor collect --driver operator` (collection/operator.py). Costs are per
    metre relative to open ground (1); m, m/s, rad/s, s. Stuck: ``stuck_window_s``, ``stuck_fraction``
    (StuckCriterion, config/control.py), then a recovery of ``recovery_s``."""

    cell_m: float = 0.2               # planning grid
    clearance_m: float = 0.6          # solids grown by this (Spot's half length, and a margin)
    blocked_cost: float = 200.0       # inside a grown solid: finite, so a robot too close still gets out
    bush_cost: float = 12.0
    vine_cost: float = 4.0
    grass_cost: float = 0.3
    route_fraction: float = 0.6       # waypoints near the world's start-goal route (its vegetation)
    waypoint_min_m: float = 8.0
    waypoint_max_m: float = 20.0
    waypoint_timeout_s: float = 60.0  # give a waypoint up after this long
    lookahead_m: float = 1.2          # the bearing to follow: lowest cost-to-go on this circle
    turn_penalty: float = 0.5         # cost per rad of bearing change, so the operator does not wobble
    turn_gain: float = 1.5            # rad/s per rad of heading error
    cruise_vx: float = 0.55
    noise_theta: float = 1.0          # OU noise on the commands: reversion 1/s ...
    noise_sigma: tuple[float, float, float] = (0.12, 0.1, 0.25)   # ... and scale per axis per sqrt(s)
    explore_rate_per_s: float = 0.03  # random-command spells start this often ...
    explore_s: float = 3.0            # ... and last up to this long
    recovery_s: float = 1.5
    # Near misses (0 = off): this often, head straight for a tree or rock 1-4 m ahead and swerve away from it at a
    # random gap of 0-near_miss_max_gap_m (body front to its surface), or with near_miss_contact_fraction never
    # swerve and touch it. The log then holds, at the same close-to-a-trunk states, the actions that hit it and
    # the actions that miss it: the contrast a critic needs to rank them.
    near_miss_rate_per_s: float = 0.0
    near_miss_max_gap_m: float = 1.2
    near_miss_contact_fraction: float = 0.3
    near_miss_swerve_s: tuple[float, float] = (1.0, 2.0)

    def validate(self):
        problems = super().validate() + \
            positive(self, "cell_m", "blocked_cost", "waypoint_min_m", "waypoint_timeout_s", "lookahead_m",
                     "turn_gain", "cruise_vx", "noise_theta", "explore_s", "recovery_s", "near_miss_max_gap_m") + \
            non_negative(self, "clearance_m", "bush_cost", "vine_cost", "grass_cost", "turn_penalty",
                         "explore_rate_per_s", "near_miss_rate_per_s")
        if self.waypoint_max_m < self.waypoint_min_m:
            problems.append(("waypoint_max_m", "must be >= waypoint_min_m"))
        if any(s < 0 for s in self.noise_sigma):
            problems.append(("noise_sigma", "must be >= 0"))
        lo, hi = self.near_miss_swerve_s
        if not 0 < lo <= hi:
            problems.append(("near_miss_swerve_s", "must be [min, max] seconds with 0 < min <= max"))
        return problems + within(self, 0, 1, "route_fraction", "near_miss_contact_fraction")


@dataclass
class CollectConfig:
    """`spot-vapor collect`: command rate and duration (Spot-style expiring commands), logging cadence."""

    command_rate_hz: float = 10.0        # one command (and one log record) per tick
    command_duration_s: float = 0.5      # each command expires after this long unless replaced
    flush_interval_s: float = 1.0        # raw log flushed about this often (log time), so a crash loses <= 1 s
    # Who drives: "wander" (the random teleoperator, collection/wander.py) or "operator" (the skilled one that
    # plans through the world, collection/operator.py).
    driver: str = "wander"
    wander: WanderConfig = field(default_factory=WanderConfig)
    operator: OperatorConfig = field(default_factory=OperatorConfig)

    def validate(self):
        problems = []
        if self.driver not in ("wander", "operator"):
            problems.append(("driver", "expected 'wander' or 'operator'"))
        if not 1.0 <= self.command_rate_hz <= 50.0:
            problems.append(("command_rate_hz", "must be within 1..50 Hz"))
        return problems + positive(self, "command_duration_s", "flush_interval_s")


@dataclass
class RewardConfig:
    """Eqs. 7-10: r = beta1 r_goal + beta2 r_veg + beta3 r_energy (the paper's eq. 7 repeats beta1 on r_energy: a
    typo). Defaults keep every term O(0.1)-O(10) so the CQL regulariser is not swamped (the official code's rewards
    reached thousands).

    Eq. 8: r_goal = lambda1 d_tot / d_g if d_g > d_th else lambda2.
    Eq. 9: r_veg = -sum_k eta_k mean_{A_k} C_i, A_k the intensity-map cells whose centres lie within veg_radii_m[k]
    of the robot (C_i in [0, 100]).
    Eq. 10: r_energy = -epsilon I_b (I_b in A).
    ``collision_penalty`` and ``progress_weight`` are not in the paper. The penalty is subtracted on the terminal
    collision step, because a terminal that cuts off a stretch of negative vegetation/energy rewards would otherwise
    look attractive: it must exceed the discounted cost of carrying on. ``progress_weight`` (kappa) adds
    kappa (d_g(t) - d_g(t+1)) per step (datasets/rewards.py: potential-based, so optimal behaviour is unchanged).
    0 for both gives the paper's reward.

    Scale, measured on the 125-minute, 50-world sim dataset (docs/learning.md): weights of lambda1 0.1,
    lambda2 10, eta 0.15/0.10/0.05, epsilon 0.05 give -1.2 per tick on average, so living on costs about as much as a
    crash (-100) and hovering near a goal (lambda1 d_tot / d_g per tick, forever) pays more than reaching it
    (lambda2 once). These weights keep a crash clearly the dearest outcome, lambda2 above the value of hovering, and
    goal progress worth kappa per metre.

    Vegetation against progress: with eta 0.04/0.025/0.0125 and kappa 3, the densest vegetation of the sim data
    costs 17x the progress made through it, so standing for ever at the edge of a dense vine band is worth more
    than crossing it to a goal 10 m beyond (-23 against -71: tests/unit/test_rewards.py), and critics trained on it
    freeze there. eta / 4 and kappa 10 make crossing pay (+34 against -10) while pushing 2 m through a bush still
    loses to a 3 m detour (docs/data.md, docs/results/vapor-crossing-reward).
    """

    beta1: float = 1.0
    beta2: float = 1.0
    beta3: float = 1.0
    lambda1: float = 0.01
    lambda2: float = 40.0
    d_th_m: float = 1.0
    veg_radii_m: tuple[float, float, float] = (0.5, 1.5, 2.5)
    # C_i in [0, 100]; the body hides most of A_1 from the LiDAR.
    eta: tuple[float, float, float] = (0.01, 0.00625, 0.003125)
    epsilon: float = 0.01
    progress_weight: float = 10.0
    collision_penalty: float = 150.0

    def validate(self):
        problems = positive(self, "d_th_m") + non_negative(self, "beta1", "beta2", "beta3", "lambda1", "lambda2")
        if not all(r > 0 for r in self.veg_radii_m) or list(self.veg_radii_m) != sorted(self.veg_radii_m):
            problems.append(("veg_radii_m", "must be positive and increasing"))
        if not self.eta[0] > self.eta[1] > self.eta[2] >= 0:
            problems.append(("eta", "need eta1 > eta2 > eta3 >= 0 (the paper's ordering)"))
        problems += non_negative(self, "epsilon")
        if self.collision_penalty < 0:
            problems.append(("collision_penalty", "must be >= 0 (it is subtracted)"))
        return problems + non_negative(self, "progress_weight")


@dataclass
class DatasetConfig:
    """`spot-vapor dataset`: goal relabelling of raw logs into goal-conditioned episodes (paper section III.B).

    A goal is a tick later in the same run whose straight-line (euclidean) distance from the start tick's position
    lies in [goal_min_m, goal_max_m] (the paper: "~8-20 meters away from the robot's initial position").
    """

    episodes_per_run: int = 40
    goal_min_m: float = 8.0
    goal_max_m: float = 20.0
    # An episode is at most this many ticks (a goal further along the log than this is not drawn).
    max_episode_ticks: int = 1200
    # Each transition spans this many logged ticks: s at tick t, s' at t + k (or the terminal tick, if sooner), the
    # action is the mean command over the span, the reward the sum of the per-tick rewards. 5 ticks = 0.5 s at 10 Hz,
    # the planner's dt_s and command duration: Q(s, a) then scores "hold a for 0.5 s", the planner's question, and the
    # effect of an action on s' is 5x larger than at one tick (a larger action gap for the critic to learn).
    ticks_per_transition: int = 5
    # action_scale (vx, vy, wz): null -> from control.limits (max(|vx_min|, vx_max), vy_max, wz_max), so dataset
    # actions in [-1, 1] mean the same as the planner's candidates.
    action_scale: tuple[float, float, float] | None = None
    # Bad or truncated logs: "skip" (warn, count, list them in the summary and meta) or "error" (stop, name the file).
    on_bad_log: str = "skip"
    # Standing-still transitions (s' = s, a = 0) added per driven transition, at ticks drawn uniformly from each
    # episode, so the critic fits what holding still is worth instead of extrapolating it. 0 (none) is the shipped
    # recipe: at 0.05 the critic froze more in the loop, not less (docs/results/vapor-standing).
    standing_fraction: float = 0.0

    def validate(self):
        problems = at_least(self, 1, "episodes_per_run")
        if not 0 < self.goal_min_m < self.goal_max_m:
            problems.append(("goal_min_m", "need 0 < goal_min_m < goal_max_m"))
        problems += at_least(self, 2, "max_episode_ticks") + at_least(self, 1, "ticks_per_transition")
        if self.action_scale is not None and not all(s > 0 for s in self.action_scale):
            problems.append(("action_scale", "must be > 0"))
        if not 0.0 <= self.standing_fraction <= 1.0:
            problems.append(("standing_fraction", "must be in [0, 1]"))
        if self.on_bad_log not in ("skip", "error"):
            problems.append(("on_bad_log", "expected 'skip' or 'error'"))
        return problems


@dataclass
class LearningConfig:
    """Offline RL: the discount and batch size the algorithms share, and each part's section."""

    # Discount per transition (dataset.ticks_per_transition ticks: 0.5 s by default; 0.97 ~ 0.994 per 0.1 s tick).
    gamma: float = 0.97
    batch_size: int = 256
    network: NetworkConfig = field(default_factory=NetworkConfig)
    cql: CQLConfig = field(default_factory=CQLConfig)
    iql: IQLConfig = field(default_factory=IQLConfig)
    bc: BCConfig = field(default_factory=BCConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    collect: CollectConfig = field(default_factory=CollectConfig)
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)

    def validate(self):
        return within(self, 0, 1, "gamma", bounds="[)") + within(self, 1, MAX_BATCH_SIZE, "batch_size")
