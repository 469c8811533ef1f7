"""SpotVapor-v0: the simulated Spot, the loop's perception and end checks, and the datasets' reward behind
Gymnasium's API.

    env = gymnasium.make("SpotVapor-v0", world="scenario1", setting="system", config=None, render_mode=None)

``world``: a bundled world name, a world file or a World; ``setting``: "system" (the observation's goal is the
route planner's sub-goal, as `spot-vapor run` gives every method) or "local" (the goal itself, as in the paper and in
the datasets); ``config``: a Config, a configuration YAML or None (configs/default.yaml).

It is not a second control loop: it drives the parts run_trial drives (control/loop.py), in the same order, and
the agent takes the place of the planner and scorer. One tick (1 / control.rate_hz): send the command (Spot's expiry
control.command_duration_s), let the tick's time pass, read the state and the latest scan, the route's sub-goal
(system setting), perceive (perception.Perception: cost maps, S_p, terrain memory), check the end
(control/outcome.EndChecks). The simulator's odometry is its world frame, so poses, the goal and the fence (the
world's bounds) need no anchoring here.

Spaces (shapes and units):
    observation  Dict: maps Box(0, 100, (3, n, n), float32) [intensity, height, goal] as the critic reads them
                 (perception.observation.network_inputs), stability Box(0, inf, (2,), float32) S_p, goal (2,)
                 float32 body frame (m, x forward, y left), velocity (3,) float32 measured vx, vy (m/s), wz (rad/s).
    action       Box(3,) float64 vx, vy (m/s), wz (rad/s) in the body frame within V_s (control.limits); an action
                 outside is clipped to it, as the loop clips a policy's. float64 so that a dataset's normalised
                 float32 action times action_scale is stored exactly (gym/minari_dataset.py).

A step holds the action for learning.dataset.ticks_per_transition ticks (5 x 0.1 s = 0.5 s: one decision of the loop,
one transition of the datasets), fewer when a tick ends the episode. Its reward is the sum over those ticks of the
per-tick reward ``spot-vapor dataset`` gives (datasets/rewards.total_reward: eqs. 7-10, progress to the goal, the
collision penalty on the tick that touched a solid), with d_tot the start-goal distance; distances are to the goal
itself in either setting.

``terminated``: reached, collision or entrapped; ``truncated``: timeout (the world's time_limit_s) or out_of_bounds.
``info``: outcome ("" until the episode ends) and its message, ticks since the reset, time_s, current_a (battery
current of the last tick, A), contacts (stems of grass, bush and vine touching the legs; solid: the solid touched or
""), goal_distance_m, reward_terms (4,) the unweighted r_goal, r_veg, r_energy, r_progress summed over the step.

``reset(seed=...)`` draws the episode's start jitter and vegetation seed from the env's generator
(evaluation/trials.jitter_world, the evaluation's variation), so the same seed gives the same episode;
``reset(options={"vary": False})`` runs the world as written (the evaluation's trial 0).
``render()`` with render_mode "rgb_array": a top-down picture of the world, the path and the body (gym/render.py).
``last_observation``: the perception Observation of the last tick, what the loop's scorers read (gym/agent.py).
"""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces

from spot_vapor.control.loop import SETTINGS
from spot_vapor.control.outcome import EndChecks, EntrapmentDetector

TERMINAL = ("reached", "collision", "entrapped")
TRUNCATING = ("timeout", "out_of_bounds")
CONTACT_KINDS = ("grass", "bush", "vine")


def load_env_config(config):
    """A Config from a Config, a YAML path or None (the default configuration)."""
    from spot_vapor.config import Config, load_config

    return config if isinstance(config, Config) else load_config(config)


def load_env_world(world):
    """A World from a World, a bundled world name or a world file."""
    from spot_vapor.sim.world import World, load_world, resolve_world

    return world if isinstance(world, World) else load_world(resolve_world(world))


class SpotVaporEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, world="demo", setting: str = "system", config=None, render_mode: str | None = None):
        from spot_vapor.control.route import RoutePlanner
        from spot_vapor.datasets.rewards import neighbourhood_masks
        from spot_vapor.perception.observation import Perception

        if setting not in SETTINGS:
            raise ValueError(f"setting must be one of {', '.join(SETTINGS)}, got {setting!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.config = load_env_config(config)
        self.world = load_env_world(world)
        self.setting, self.render_mode = setting, render_mode
        ctl, pcfg = self.config.control, self.config.perception
        self.tick_s = 1.0 / ctl.rate_hz
        self.ticks_per_step = int(self.config.learning.dataset.ticks_per_transition)
        n = pcfg.map_size
        unbounded = dict(low=-np.inf, high=np.inf, dtype=np.float32)
        self.observation_space = spaces.Dict({
            "maps": spaces.Box(0.0, 100.0, (3, n, n), np.float32),
            "stability": spaces.Box(0.0, np.inf, (2,), np.float32),
            "goal": spaces.Box(shape=(2,), **unbounded),
            "velocity": spaces.Box(shape=(3,), **unbounded),
        })
        lim = ctl.limits
        self.action_space = spaces.Box(np.array([lim.vx_min, -lim.vy_max, -lim.wz_max]),
                                       np.array([lim.vx_max, lim.vy_max, lim.wz_max]), (3,), np.float64)
        self.perception = Perception(pcfg)
        self.route = RoutePlanner(ctl.route)
        self.reward_masks = neighbourhood_masks(n, pcfg.cell_size_m, self.config.learning.rewards.veg_radii_m)
        self.backend = None
        self.episode_world = self.world
        self.last_observation = None
        self.outcome, self.message = "", ""
        self.renderer = self.renderer_world = None
        self.path: list[tuple[float, float]] = []

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        from spot_vapor.driver.sim_backend import SimBackend
        from spot_vapor.evaluation.trials import jitter_world
        from spot_vapor.perception.geofence import Geofence

        super().reset(seed=seed)
        self._close_backend()
        vary = (options or {}).get("vary", True)
        world = self.episode_world = jitter_world(self.world, self.np_random, "this episode") if vary else self.world
        self.backend = SimBackend(world, self.config.sim, seed=world.seed)
        self.backend.connect()
        self.backend.stand()
        state = self.backend.read_state()
        self.goal_xy = (world.goal.x, world.goal.y)
        fence = Geofence.from_bounds(world.bounds).transformed((0.0, 0.0, 0.0), "odom")
        self.perception.reset(self.goal_xy, (state.x, state.y), fence)
        self.route.reset()
        self.end_checks = EndChecks(world.goal.tolerance, world.time_limit_s, world.bounds,
                                    EntrapmentDetector(window_s=self.config.control.entrapment_window_s))
        self.t_start = self.backend.now()
        self.command = np.zeros(3)
        self.ticks, self.outcome, self.message = 0, "", ""
        self.path = []
        ended = self._perceive(state)
        if ended is not None:
            raise RuntimeError(f"{world.source}: the episode ended at its start ({ended[0]}: {ended[1]})")
        return self._observation(), self._info(np.zeros(4))

    def step(self, action):
        from spot_vapor.control.window import clip_to_limits
        from spot_vapor.datasets.rewards import total_reward

        if self.backend is None:
            raise RuntimeError("call reset() before step()")
        if self.outcome:
            raise RuntimeError(f"the episode has ended ({self.outcome}): call reset()")
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != (3,) or not np.all(np.isfinite(action)):
            raise ValueError(f"an action is 3 finite numbers vx, vy, wz, got {action.tolist()}")
        self.command = clip_to_limits(action, self.config.control)
        duration = self.config.control.command_duration_s
        distances = [self._goal_distance()]
        intensity, current = [], []
        ended = None
        for _ in range(self.ticks_per_step):
            self.backend.send_velocity(*(float(v) for v in self.command), duration)
            self.backend.sleep(self.tick_s)
            self.ticks += 1
            ended = self._perceive(self.backend.read_state())
            distances.append(self._goal_distance())
            intensity.append(self.last_observation.maps[0])
            current.append(self.state.battery_current_a)
            if ended is not None:
                self.outcome, self.message = ended
                break
        ticks = len(current)
        collided = np.zeros(ticks, dtype=bool)
        collided[-1] = self.outcome == "collision"
        distances = np.asarray(distances)
        rewards, terms = total_reward(distances[1:], np.full(ticks, self.perception.d_tot), np.stack(intensity),
                                      np.asarray(current), collided, self.reward_masks,
                                      self.config.learning.rewards, d_prev=distances[:-1])
        return (self._observation(), float(np.sum(rewards, dtype=np.float64)), self.outcome in TERMINAL,
                self.outcome in TRUNCATING, self._info(terms.sum(axis=0, dtype=np.float64)))

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.backend is None:
            raise RuntimeError("call reset() before render()")
        from spot_vapor.gym.render import TopDownRenderer

        if self.renderer is None or self.renderer_world is not self.episode_world:     # a new episode's plants
            self.renderer, self.renderer_world = TopDownRenderer(self.episode_world), self.episode_world
        return self.renderer.frame((self.state.x, self.state.y, self.state.yaw), np.asarray(self.path))

    def close(self):
        self._close_backend()
        self.renderer = None

    # ------------------------------------------------------------------ one tick
    def _perceive(self, state):
        """The tick's route sub-goal, perception and end check (control/loop.py's order) for ``state``; returns
        (outcome, message) when the tick ends the episode, else None."""
        self.state = state
        now = self.backend.now()
        if state.is_finite():
            self.path.append((state.x, state.y))
        subgoal = self.goal_xy
        if self.setting == "system":
            subgoal = self.route.subgoal(self.perception.memory, state.x, state.y, self.goal_xy, now)
        self.last_observation = self.perception.observe(state, self.backend.read_scan(), goal_xy=subgoal)
        return self.end_checks.check(state, (state.x, state.y, state.yaw), self._goal_distance(), self.command,
                                     now - self.t_start)

    def _goal_distance(self) -> float:
        return float(np.hypot(self.goal_xy[0] - self.state.x, self.goal_xy[1] - self.state.y))

    def _observation(self) -> dict:
        from spot_vapor.perception.observation import network_inputs

        obs = self.last_observation
        maps, stability = network_inputs(obs)
        return {"maps": maps, "stability": stability,
                "goal": np.asarray(obs.goal_body, dtype=np.float32).copy(),
                "velocity": np.asarray(obs.velocity, dtype=np.float32).copy()}

    def _info(self, reward_terms: np.ndarray) -> dict:
        state = self.state
        vegetation = state.extras.get("vegetation_contacts", {})
        contacts = {kind: int(vegetation.get(kind, 0)) for kind in CONTACT_KINDS}
        contacts["solid"] = state.solid_contact or ""
        return {"outcome": self.outcome, "message": self.message, "ticks": self.ticks,
                "time_s": float(self.backend.now() - self.t_start), "current_a": float(state.battery_current_a),
                "contacts": contacts, "goal_distance_m": self._goal_distance(),
                "reward_terms": np.asarray(reward_terms, dtype=np.float64)}

    def _close_backend(self) -> None:
        if self.backend is not None:
            self.backend.close()
            self.backend = None
