"""The control loop: ``run_trial`` drives one backend toward one goal with one scorer and reports the outcome.

One tick (``control.rate_hz``, paced only with ``backend.now()`` / ``backend.sleep()`` so the same loop runs in
real time on Spot and faster than real time in the simulator):

    read state + latest scan -> end checks -> safety input checks -> route sub-goal -> perceive (maps, terrain
    memory) -> context switch (eq. 11) -> plan V_s ∩ V_r ∩ V_a -> score all candidates in one batch -> argmax
    (eq. 12) -> safety -> send_velocity(duration)

Two settings (``setting``):
- ``system`` (the default): the route planner (route.py) turns the goal into a sub-goal a few metres along a grid
  route over the terrain memory's solids, and every method gets it as its goal (the goal map, and an end-to-end
  policy's goal input). The end checks use the goal itself.
- ``local``: no route layer, as in the paper: every method navigates to the goal itself.

The geofence (perception/geofence.py; with a world, its bounds) is solid to V_a and the route in both settings.

A Policy scorer (has ``act``) replaces plan/score/argmax by its action clipped to V_s (see scorers/base.py).
When the robot is stuck (recovery.py), a short straight move away replaces the decision, for every method.

Decisions are held: the chosen command is sent again for ``control.decision_period_s`` (0.5 s, the span of one
dataset transition) unless the context switch changes the plane or (planner methods) the command stops being
admissible; perception, the end checks and the safety checks still run every tick.

End of a trial, checked every tick in this order (outcome.EndChecks): ``collision`` (state.solid_contact is not
None; the real robot always reports None), ``out_of_bounds`` (world bounds, when a world is given), ``reached``
(within goal tolerance), ``entrapped`` (outcome.EntrapmentDetector, the definition `spot-vapor drive` uses),
``timeout``. Aborted runs:
``stopped`` (SIGINT/SIGTERM or ``stop_request``), ``error`` (BackendError). Every exit path calls
``backend.stop()``; the caller's context manager closes the backend.

Frames: the backend reports odom poses. A goal may be given relative to the start pose (x forward, y left), in the
world file's frame or in odom. With a world, odom is mapped to the world frame through the start pose
(world = world.start ∘ odom_start^-1 ∘ odom), which holds whether a backend's odom starts at the world pose or at
zero; trajectories, bounds and plots use the world frame then.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from spot_vapor.config import to_dict
from spot_vapor.control.context import ContextSwitch, plans_holonomic
from spot_vapor.control.outcome import EndChecks, EntrapmentDetector, path_length
from spot_vapor.control.recovery import Recovery
from spot_vapor.control.route import RoutePlanner
from spot_vapor.control.safety import Safety, StopSignals, observation_is_finite
from spot_vapor.control.scorers.base import best_index, check_scorer, is_policy
from spot_vapor.control.telemetry import RunLog, jsonable
from spot_vapor.control.window import Planner, clip_to_limits
from spot_vapor.core.types import BackendError
from spot_vapor.perception.geofence import Geofence

log = logging.getLogger(__name__)

SETTINGS = ("system", "local")
FREEZE_SPEED = 0.05      # m/s and rad/s: a chosen command under this in every axis is standing still


@dataclass
class TrialResult:
    """Outcome of one trial. Distances in m, times in s (backend clock), current in A.

    trajectory: (T, 2) body-centre positions, one per tick (world frame with a world, else odom).
    modes: (T,) per-tick mode: holonomic | nonholonomic | policy | recovery (control/recovery.py) | stopped
        (safety zeroed the command).
    scorer_ms / tick_ms: per-tick wall-clock compute times (scorer alone; whole tick without the sleep).
    freezing_fraction: share of the ticks on which the planner or policy itself chose to stand still (a command
        under FREEZE_SPEED in every axis; recovery and safety stops do not count): the critic that ranks standing
        still above every way forward times out without a word otherwise.
    route: (P, 2) the route planner's last route (same frame as trajectory; empty when the scorer did not follow it).
    """

    outcome: str
    time_s: float
    path_length_m: float
    normalized_path_length: float
    mean_current_a: float
    mode_switches: int
    trajectory: np.ndarray
    modes: list[str]
    scorer_ms: list[float]
    tick_ms: list[float]
    message: str = ""
    scorer: str = ""
    goal_xy: tuple[float, float] = (math.nan, math.nan)   # same frame as trajectory
    start_xy: tuple[float, float] = (math.nan, math.nan)
    final_goal_distance_m: float = math.nan
    ticks: int = 0
    recoveries: int = 0
    freezing_fraction: float = math.nan
    route: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    safety_stops: dict[str, int] = field(default_factory=dict)
    log_path: str | None = None
    plot_path: str | None = None

    @property
    def reached(self) -> bool:
        return self.outcome == "reached"

    def summary(self) -> dict:
        """JSON-safe dict without the per-tick arrays (what `spot-vapor run --json` prints)."""
        def stats(values):
            if not values:
                return {"median": None, "p95": None, "max": None}
            a = np.asarray(values)
            return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max())}

        return jsonable({
            "outcome": self.outcome, "time_s": self.time_s, "path_length_m": self.path_length_m,
            "normalized_path_length": self.normalized_path_length, "mean_current_a": self.mean_current_a,
            "mode_switches": self.mode_switches, "message": self.message, "scorer": self.scorer,
            "goal_xy": list(self.goal_xy), "start_xy": list(self.start_xy),
            "final_goal_distance_m": self.final_goal_distance_m, "ticks": self.ticks, "recoveries": self.recoveries,
            "freezing_fraction": self.freezing_fraction,
            "safety_stops": self.safety_stops, "scorer_ms": stats(self.scorer_ms), "tick_ms": stats(self.tick_ms),
            "log_path": self.log_path, "plot_path": self.plot_path,
        })


@dataclass
class HeldDecision:
    """The command chosen at the last decision, held for ``control.decision_period_s``: the critic scored it as a
    0.5 s action (the dataset's transitions span 0.5 s), so re-deciding every 0.1 s tick lets noise in Q flip the
    argmax back and forth (forward, backward, forward: the robot dithers in place)."""

    command: np.ndarray
    mode: str
    holonomic: bool
    until_s: float

    def still_valid(self, elapsed: float, holonomic: bool, obs, planner, policy: bool) -> bool:
        """Keep it while the period lasts, the context switch keeps the plane, and (planner methods) the command
        is still admissible in this tick's maps."""
        if elapsed >= self.until_s - 1e-9 or holonomic != self.holonomic:
            return False
        return policy or planner.is_admissible(obs, self.command)


def compose(a, b):
    """Pose a ∘ b for (x, y, yaw) tuples."""
    ca, sa = math.cos(a[2]), math.sin(a[2])
    return (a[0] + ca * b[0] - sa * b[1], a[1] + sa * b[0] + ca * b[1], a[2] + b[2])


def inverse(a):
    ca, sa = math.cos(a[2]), math.sin(a[2])
    return (-ca * a[0] - sa * a[1], sa * a[0] - ca * a[1], -a[2])


def default_perception(config):
    from spot_vapor.perception.observation import Perception

    return Perception(config.perception)


def run_trial(backend, goal, scorer, config, *, goal_frame: str = "relative", world=None, log_dir=None,
              log_name: str | None = None, perception=None, seed: int | None = None, stand: bool = True,
              handle_signals: bool = True, stop_request: StopSignals | None = None, plot: bool = True,
              time_limit_s: float | None = None, setting: str = "system",
              geofence: Geofence | None = None) -> TrialResult:
    """Run one trial on a connected ``backend``; return its TrialResult.

    Args:
        backend: a connected Backend (the caller owns ``with backend:``). ``stand()`` is called first if ``stand``.
        goal: (x, y) in ``goal_frame``, or None for the world's goal (needs ``world``).
        scorer: a Scorer or Policy (scorers/base.py).
        config: the whole Config.
        goal_frame: "relative" (to the start pose: x forward, y left), "world" (needs world) or "odom".
        world: optional World: bounds, time limit, goal tolerance, and the map for the plot. None on a real robot
            (time limit and goal tolerance then come from ``config.control``).
        log_dir: write ``<log_name>.jsonl`` telemetry (and the trajectory PNG if ``plot``) there.
        perception: a Perception to reuse (default: a new one with the shipped stability model).
        seed: recorded in the telemetry header (the backend was seeded when it was made).
        handle_signals: turn SIGINT/SIGTERM into outcome "stopped" (main thread only).
        stop_request: an external StopSignals whose ``request()`` ends the trial with "stopped".
        time_limit_s: override the world's / config's time limit.
        setting: "system" (route sub-goals for every method) or "local" (every method gets the goal itself).
        geofence: the site's boundary (its frame "start" is the goal's "relative"); None with a world: the world's
            bounds; None without one: no fence.
    """
    goal, goal_frame, geofence = _checked_goal(goal, goal_frame, world, setting, geofence)
    trial = Trial(backend, goal, check_scorer(scorer), config, goal_frame=goal_frame, world=world,
                  log_dir=log_dir, log_name=log_name, perception=perception, seed=seed, setting=setting,
                  geofence=geofence, time_limit_s=time_limit_s,
                  signals=stop_request or StopSignals(install=handle_signals))
    try:
        with trial.signals:
            if trial.start(stand):
                while trial.tick():
                    pass
    finally:
        trial.stop_robot()
    return trial.report(plot)


def _checked_goal(goal, goal_frame: str, world, setting: str, geofence):
    """The goal, its frame and the geofence run_trial uses, or a ValueError naming the argument that is wrong."""
    if goal_frame not in ("relative", "world", "odom"):
        raise ValueError(f"goal_frame must be relative, world or odom, got {goal_frame!r}")
    if setting not in SETTINGS:
        raise ValueError(f"setting must be one of {', '.join(SETTINGS)}, got {setting!r}")
    if geofence is None and world is not None:
        geofence = Geofence.from_bounds(world.bounds)
    if geofence is not None and geofence.frame == "world" and world is None:
        raise ValueError("a geofence in the world frame needs a world")
    if goal is None:
        if world is None:
            raise ValueError("run_trial needs a goal when no world is given")
        goal, goal_frame = (world.goal.x, world.goal.y), "world"
    if goal_frame == "world" and world is None:
        raise ValueError("goal_frame='world' needs a world")
    return goal, goal_frame, geofence


@dataclass
class Frames:
    """Where the trial's poses live (module docstring, "Frames"): ``anchor`` maps odom to the reporting frame (the
    world frame with a world, else odom itself); the goal in odom and in the reporting frame; the start position;
    the geofence in odom."""

    odom0: tuple[float, float, float]
    anchor: tuple[float, float, float]
    goal_odom: tuple[float, float]
    goal_xy: tuple[float, float]
    start_xy: tuple[float, float]
    fence_odom: Geofence | None

    @classmethod
    def at_start(cls, first, world, goal, goal_frame: str, geofence: Geofence | None) -> "Frames":
        odom0 = (first.x, first.y, first.yaw)
        if world is not None:
            anchor = compose((world.start.x, world.start.y, world.start.yaw), inverse(odom0))
        else:
            anchor = (0.0, 0.0, 0.0)
        if goal_frame == "relative":
            goal_odom = compose(odom0, (goal[0], goal[1], 0.0))[:2]
        elif goal_frame == "world":
            goal_odom = compose(inverse(anchor), (goal[0], goal[1], 0.0))[:2]
        else:
            goal_odom = (float(goal[0]), float(goal[1]))
        fence_odom = None
        if geofence is not None:
            to_odom = {"start": odom0, "world": inverse(anchor), "odom": (0.0, 0.0, 0.0)}[geofence.frame]
            fence_odom = geofence.transformed(to_odom, "odom")
        goal_xy = compose(anchor, (goal_odom[0], goal_odom[1], 0.0))[:2]
        return cls(odom0, anchor, goal_odom, goal_xy, compose(anchor, odom0)[:2], fence_odom)

    def to_frame(self, pose):
        """An odom pose (x, y, yaw) in the reporting frame."""
        return compose(self.anchor, pose)


@dataclass
class Decision:
    """What one tick decided before safety: the command, its mode, a safety problem if any (safety.py), and what
    the telemetry records of how it came about."""

    chosen: np.ndarray
    mode: str = "stopped"
    problem: str | None = None
    subgoal: tuple[float, float] | None = None
    context: object = None                 # the eq. 11 decision (context.py), None when the tick stopped early
    best_score: float | None = None
    candidates: int = 0
    ms: dict = field(default_factory=lambda: {"route": None, "perception": None, "plan": None, "score": None})


class Trial:
    """One trial's components and running record. ``run_trial`` is the sequence: start, tick until the trial
    ends, stop the robot, report. Each tick: sense -> end checks -> decide (route, perceive, select, recover) ->
    safety -> actuate -> record -> pace."""

    def __init__(self, backend, goal, scorer, config, *, goal_frame, world, log_dir, log_name, perception, seed,
                 setting, geofence, time_limit_s, signals):
        ctl = self.ctl = config.control
        self.backend, self.goal, self.scorer, self.config = backend, goal, scorer, config
        self.goal_frame, self.world, self.seed, self.setting, self.geofence = goal_frame, world, seed, setting, geofence
        self.tolerance = world.goal.tolerance if world is not None else ctl.goal_tolerance_m
        self.limit_s = time_limit_s if time_limit_s is not None else (
            world.time_limit_s if world is not None else ctl.time_limit_s)

        self.perception = perception or default_perception(config)
        self.planner = Planner(ctl, config.perception.cell_size_m)
        self.context = ContextSwitch(ctl.context, config.perception.cell_size_m)
        self.route = RoutePlanner(ctl.route)
        self.recovery = Recovery(ctl.recovery, 1.0 / ctl.rate_hz, config.perception.robot_box)
        self.safety = Safety(ctl)
        self.end_checks = EndChecks(self.tolerance, self.limit_s, world.bounds if world is not None else None,
                                    EntrapmentDetector(window_s=ctl.entrapment_window_s))
        self.policy = is_policy(scorer)
        self.follows_route = setting == "system"
        scorer.reset()
        self.period = 1.0 / ctl.rate_hz
        name = log_name or f"run-{scorer.name}" + (f"-seed{seed}" if seed is not None else "")
        self.runlog = RunLog(log_dir, name)
        self.signals = signals

        self.trajectory, self.modes, self.currents, self.scorer_ms, self.tick_ms = [], [], [], [], []
        self.safety_stops: dict[str, int] = {}
        self.mode_switches, self.last_holonomic = 0, None
        self.hold: HeldDecision | None = None
        self.outcome, self.message = None, ""
        self.command = np.zeros(3)               # what the robot is executing: the command sent last tick
        self.frames: Frames | None = None
        self.goal_distance = math.nan
        self.t_start = self.next_t = math.nan
        self.ticks = self.frozen_ticks = 0

    # -- start and stop -------------------------------------------------------------------------------------------

    def start(self, stand: bool) -> bool:
        """Stand, read the first state, fix the frames, reset perception and write the telemetry header. False
        (outcome "error") when the backend fails."""
        try:
            if stand:
                self.backend.stand()
            first = self.backend.read_state()
        except BackendError as exc:
            self.outcome, self.message = "error", str(exc)
            return False
        f = self.frames = Frames.at_start(first, self.world, self.goal, self.goal_frame, self.geofence)
        self.perception.reset(f.goal_odom, f.odom0[:2], f.fence_odom)
        self.context.reset()
        geofence = self.geofence
        self.runlog.header(config=to_dict(self.config), world=_world_info(self.world), seed=self.seed,
                           scorer={"name": self.scorer.name, **self.scorer.info()},
                           backend=getattr(self.backend, "name", type(self.backend).__name__),
                           goal={"frame": self.goal_frame, "given": list(self.goal), "odom": list(f.goal_odom),
                                 "reporting": list(f.goal_xy), "tolerance_m": self.tolerance},
                           time_limit_s=self.limit_s, rate_hz=self.ctl.rate_hz, setting=self.setting,
                           geofence=None if geofence is None else {"frame": geofence.frame,
                                                                   "polygon": geofence.polygon.tolist()})
        self.t_start = self.next_t = self.backend.now()
        return True

    def stop_robot(self) -> None:
        """Every exit path: stop the robot. A stop that fails is in the message (and an error outcome if there was
        none); an exception propagating from a tick (a scorer bug) is logged as an error before it goes on."""
        try:
            self.backend.stop()
        except BackendError as exc:  # the robot may already be gone; the user hears it in the message
            self.message = (self.message + "; " if self.message else "") + f"stop failed: {exc}"
            if self.outcome is None:
                self.outcome = "error"
        if self.outcome is None:  # an exception is propagating: the log says so, then it propagates
            self.runlog.write({"type": "result", "outcome": "error", "message": "aborted by an exception",
                               "ticks": self.ticks})
            self.runlog.close()

    # -- one tick -------------------------------------------------------------------------------------------------

    def tick(self) -> bool:
        """One control tick; False once the trial has an outcome."""
        tick_begin = time.perf_counter()
        if self.signals.requested:
            self.outcome, self.message = "stopped", f"stopped by {self.signals.requested}"
            return False
        sensed = self.sense()
        if sensed is None:
            return False
        state, scan, now = sensed
        elapsed = now - self.t_start
        pose = self.track(state)
        ended = self.end_checks.check(state, pose, self.goal_distance, self.command, elapsed)
        if ended is not None:                     # order documented in the module docstring
            self.outcome, self.message = ended
            return False
        decision = self.decide(state, scan, now, elapsed)
        sent, reason = self.safety.filter(decision.chosen, decision.problem)
        if reason is not None:
            decision.mode = "stopped"
            self.safety_stops[reason] = self.safety_stops.get(reason, 0) + 1
        if not self.actuate(sent):
            return False
        self.record(tick_begin, elapsed, state, pose, sent, reason, decision)
        self.pace()
        return True

    def sense(self):
        """(state, scan, now) from the backend, or None (outcome "error") when it fails."""
        try:
            return self.backend.read_state(), self.backend.read_scan(), self.backend.now()
        except BackendError as exc:
            self.outcome, self.message = "error", str(exc)
            return None

    def track(self, state):
        """The pose in the reporting frame; a finite state extends the trajectory and the current record and
        updates the distance to the goal."""
        pose = self.frames.to_frame((state.x, state.y, state.yaw))
        if state.is_finite():
            self.trajectory.append(pose[:2])
            self.currents.append(state.battery_current_a)
            goal_xy = self.frames.goal_xy
            self.goal_distance = math.hypot(goal_xy[0] - pose[0], goal_xy[1] - pose[1])
        return pose

    def decide(self, state, scan, now: float, elapsed: float) -> Decision:
        """Route sub-goal -> perceive -> select a command -> recovery, unless the inputs fail safety's checks."""
        decision = Decision(chosen=np.zeros(3), problem=self.safety.input_problem(state, scan, now))
        if decision.problem in ("nonfinite_state", "no_state"):
            self.hold = None                     # after any stop, decide afresh
            return decision
        ms = decision.ms
        t0 = time.perf_counter()
        goal_odom = self.frames.goal_odom
        decision.subgoal = self.route.subgoal(self.perception.memory, state.x, state.y, goal_odom, now) \
            if self.follows_route else goal_odom
        ms["route"] = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        obs = self.perception.observe(state, scan, goal_xy=decision.subgoal)
        ms["perception"] = (time.perf_counter() - t0) * 1e3
        if decision.problem is None and not observation_is_finite(obs):
            decision.problem = "nonfinite_observation"
        if decision.problem is None:
            self.select(decision, obs, elapsed)
            self.recover(decision, state, obs, now)
        if decision.problem is not None:
            self.hold = None                     # after any stop, decide afresh
        return decision

    def select(self, decision: Decision, obs, elapsed: float) -> None:
        """The eq. 11 plane, then the held decision while it lasts, else the policy's action clipped to V_s, else
        the best-scored candidate of V_s ∩ V_r ∩ V_a (eq. 12's argmax)."""
        ms = decision.ms
        t0 = time.perf_counter()
        decision.context = self.context.update(obs)
        holonomic = plans_holonomic(self.scorer.planning_mode, decision.context)
        if self.hold is not None and self.hold.still_valid(elapsed, holonomic, obs, self.planner, self.policy):
            decision.chosen, decision.mode = self.hold.command.copy(), self.hold.mode   # mid-step: keep it
            return
        if self.policy:
            ms["plan"] = (time.perf_counter() - t0) * 1e3
            t0 = time.perf_counter()
            decision.chosen = clip_to_limits(self.scorer.act(obs), self.ctl)
            ms["score"] = (time.perf_counter() - t0) * 1e3
            decision.mode = "policy"
        else:
            candidates = self.planner.plan(obs, self.command, holonomic)
            ms["plan"] = (time.perf_counter() - t0) * 1e3
            t0 = time.perf_counter()
            scores = self.scorer.score(obs, candidates)
            ms["score"] = (time.perf_counter() - t0) * 1e3
            decision.candidates = len(candidates)
            index = best_index(scores)
            if index is None:
                decision.problem = "nonfinite_scores"
            else:
                decision.chosen = candidates[index].astype(np.float64)
                decision.best_score = float(np.asarray(scores).reshape(-1)[index])
                decision.mode = "holonomic" if holonomic else "nonholonomic"
                if self.last_holonomic is not None and holonomic != self.last_holonomic:
                    self.mode_switches += 1
                self.last_holonomic = holonomic
        self.scorer_ms.append(ms["score"])
        self.hold = HeldDecision(decision.chosen.copy(), decision.mode, holonomic,
                                 elapsed + self.ctl.decision_period_s)

    def recover(self, decision: Decision, state, obs, now: float) -> None:
        """When the robot is stuck (recovery.py): mark where in the terrain memory, replan the route, and send the
        recovery's move instead of the decision."""
        rescue = self.recovery.update(now, state, self.command, obs, self.planner)
        if rescue is None:
            return
        if rescue.stuck_at is not None:
            if self.perception.memory is not None:
                self.perception.memory.mark_stuck(rescue.stuck_at)
            self.route.replan_now()
        decision.chosen, decision.mode, self.hold = rescue.command, "recovery", None

    def actuate(self, sent: np.ndarray) -> bool:
        """Send the command with its short duration; False (outcome "error") when the backend fails."""
        try:
            self.backend.send_velocity(float(sent[0]), float(sent[1]), float(sent[2]), self.ctl.command_duration_s)
        except BackendError as exc:
            self.outcome, self.message = "error", str(exc)
            return False
        self.command = sent
        return True

    def record(self, tick_begin: float, elapsed: float, state, pose, sent, reason, decision: Decision) -> None:
        self.modes.append(decision.mode)
        self.ticks += 1
        if decision.mode in ("holonomic", "nonholonomic", "policy") and np.all(np.abs(sent) < FREEZE_SPEED):
            self.frozen_ticks += 1
        self.tick_ms.append((time.perf_counter() - tick_begin) * 1e3)
        c, subgoal = decision.context, decision.subgoal
        self.runlog.write({
            "type": "tick", "tick": self.ticks, "t": elapsed, "x": pose[0], "y": pose[1], "yaw": pose[2],
            "v": [state.vx, state.vy, state.wz], "current_a": state.battery_current_a,
            "cmd": sent, "mode": decision.mode, "condition": c.condition if c else None,
            "stability_norm": c.stability_norm if c else None,
            "intensity_fraction": c.intensity_fraction if c else None,
            "score": decision.best_score, "candidates": decision.candidates, "safety": reason,
            "subgoal": list(self.frames.to_frame((subgoal[0], subgoal[1], 0.0))[:2]) if subgoal is not None else None,
            "ms": {**decision.ms, "tick": self.tick_ms[-1]},
        })

    def pace(self) -> None:
        """Sleep to the next tick on the backend's clock; an overrun does not try to catch up with a burst."""
        self.next_t += self.period
        delay = self.next_t - self.backend.now()
        if delay > 0:
            self.backend.sleep(delay)
        else:
            self.next_t = self.backend.now()

    # -- the result -----------------------------------------------------------------------------------------------

    def report(self, plot: bool) -> TrialResult:
        """The TrialResult, its plot (if asked and logging) and the telemetry's result line."""
        f = self.frames
        goal_xy, start_xy = (f.goal_xy, f.start_xy) if f is not None else ((math.nan, math.nan),) * 2
        xy = np.asarray(self.trajectory, dtype=np.float64).reshape(-1, 2)
        straight = math.hypot(goal_xy[0] - start_xy[0], goal_xy[1] - start_xy[1])
        length = path_length(xy)
        started = math.isfinite(self.t_start)
        elapsed_total = (backend_now_safe(self.backend) - self.t_start) if started else 0.0
        ticks = self.ticks
        result = TrialResult(
            outcome=self.outcome, time_s=float(elapsed_total), path_length_m=length,
            normalized_path_length=length / straight if straight > 0 else math.nan,
            mean_current_a=float(np.mean(self.currents)) if self.currents else math.nan,
            mode_switches=self.mode_switches, trajectory=xy, modes=self.modes, scorer_ms=self.scorer_ms,
            tick_ms=self.tick_ms, message=self.message, scorer=self.scorer.name, goal_xy=tuple(goal_xy),
            start_xy=tuple(start_xy), final_goal_distance_m=self.goal_distance, ticks=ticks,
            recoveries=self.recovery.count, safety_stops=self.safety_stops,
            freezing_fraction=self.frozen_ticks / ticks if ticks else math.nan,
            log_path=str(self.runlog.path) if self.runlog.path else None,
            route=np.array([f.to_frame((x, y, 0.0))[:2] for x, y in self.route.path]).reshape(-1, 2)
            if started else np.empty((0, 2)))
        if plot and self.runlog.path is not None and len(xy):
            try:
                from spot_vapor.control.plot import plot_trajectory

                png = self.runlog.stem_path.with_suffix(".png")
                plot_trajectory(png, result, self.world)
                result.plot_path = str(png)
            except Exception as exc:  # a plot must never hide the outcome
                log.warning("trajectory plot failed: %s", exc)
        self.runlog.write({"type": "result", **result.summary()})
        self.runlog.close()
        return result


def backend_now_safe(backend) -> float:
    try:
        return backend.now()
    except BackendError:
        return math.nan


def _world_info(world) -> dict | None:
    if world is None:
        return None
    return {"name": world.name, "source": world.source, "seed": world.seed, "definition": to_dict(world)}
