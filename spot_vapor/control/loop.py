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
from spot_vapor.control.scorers.base import best_index, is_policy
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
    argmax back and forth (the forward/backward dithering of the first evaluations)."""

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
    ctl = config.control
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
    tolerance = world.goal.tolerance if world is not None else ctl.goal_tolerance_m
    limit_s = time_limit_s if time_limit_s is not None else (world.time_limit_s if world is not None else ctl.time_limit_s)

    perception = perception or default_perception(config)
    planner = Planner(ctl, config.perception.cell_size_m)
    context = ContextSwitch(ctl.context, config.perception.cell_size_m)
    route = RoutePlanner(ctl.route)
    recovery = Recovery(ctl.recovery, 1.0 / ctl.rate_hz, config.perception.robot_box)
    safety = Safety(ctl)
    end_checks = EndChecks(tolerance, limit_s, world.bounds if world is not None else None,
                           EntrapmentDetector(window_s=ctl.entrapment_window_s))
    policy = is_policy(scorer)
    planning_mode = getattr(scorer, "planning_mode", "context")
    follows_route = setting == "system"
    if hasattr(scorer, "reset"):
        scorer.reset()
    period = 1.0 / ctl.rate_hz
    name = log_name or f"run-{getattr(scorer, 'name', 'scorer')}" + (f"-seed{seed}" if seed is not None else "")
    runlog = RunLog(log_dir, name)
    signals = stop_request or StopSignals(install=handle_signals)

    trajectory, modes, currents, scorer_ms, tick_ms = [], [], [], [], []
    safety_stops: dict[str, int] = {}
    mode_switches, last_holonomic = 0, None
    hold: HeldDecision | None = None
    outcome, message = None, ""
    command = np.zeros(3)
    start_xy = goal_xy = (math.nan, math.nan)
    goal_distance = math.nan
    t_start = math.nan
    ticks = frozen_ticks = 0
    try:
        with signals:
            try:
                if stand:
                    backend.stand()
                first = backend.read_state()
            except BackendError as exc:
                outcome, message = "error", str(exc)
                first = None
            if first is not None:
                odom0 = (first.x, first.y, first.yaw)
                # to_frame: odom pose -> reporting frame (world if known, else odom itself).
                if world is not None:
                    anchor = compose((world.start.x, world.start.y, world.start.yaw), inverse(odom0))
                else:
                    anchor = (0.0, 0.0, 0.0)
                to_frame = lambda p: compose(anchor, p)  # noqa: E731
                if goal_frame == "relative":
                    goal_odom = compose(odom0, (goal[0], goal[1], 0.0))[:2]
                elif goal_frame == "world":
                    goal_odom = compose(inverse(anchor), (goal[0], goal[1], 0.0))[:2]
                else:
                    goal_odom = (float(goal[0]), float(goal[1]))
                goal_xy = to_frame((goal_odom[0], goal_odom[1], 0.0))[:2]
                start_xy = to_frame(odom0)[:2]
                fence_odom = None
                if geofence is not None:
                    to_odom = {"start": odom0, "world": inverse(anchor), "odom": (0.0, 0.0, 0.0)}[geofence.frame]
                    fence_odom = geofence.transformed(to_odom, "odom")
                perception.reset(goal_odom, odom0[:2], fence_odom)
                context.reset()
                runlog.header(config=to_dict(config), world=_world_info(world), seed=seed,
                              scorer={"name": getattr(scorer, "name", type(scorer).__name__),
                                      **(scorer.info() if hasattr(scorer, "info") else {})},
                              backend=getattr(backend, "name", type(backend).__name__),
                              goal={"frame": goal_frame, "given": list(goal), "odom": list(goal_odom),
                                    "reporting": list(goal_xy), "tolerance_m": tolerance},
                              time_limit_s=limit_s, rate_hz=ctl.rate_hz, setting=setting,
                              geofence=None if geofence is None else {"frame": geofence.frame,
                                                                      "polygon": geofence.polygon.tolist()})
                t_start = backend.now()
                next_t = t_start
            while outcome is None:
                tick_begin = time.perf_counter()
                if signals.requested:
                    outcome, message = "stopped", f"stopped by {signals.requested}"
                    break
                try:
                    state = backend.read_state()
                    scan = backend.read_scan()
                    now = backend.now()
                except BackendError as exc:
                    outcome, message = "error", str(exc)
                    break
                elapsed = now - t_start
                pose = to_frame((state.x, state.y, state.yaw))
                if state.is_finite():
                    trajectory.append(pose[:2])
                    currents.append(state.battery_current_a)
                    goal_distance = math.hypot(goal_xy[0] - pose[0], goal_xy[1] - pose[1])

                # End checks (order documented in the module docstring).
                ended = end_checks.check(state, pose, goal_distance, command, elapsed)
                if ended is not None:
                    outcome, message = ended
                    break

                problem = safety.input_problem(state, scan, now)
                ms = {"route": None, "perception": None, "plan": None, "score": None}
                subgoal = None
                decision, best_score, n_candidates, mode = None, None, 0, "stopped"
                chosen = np.zeros(3)
                if problem is None or problem not in ("nonfinite_state", "no_state"):
                    t0 = time.perf_counter()
                    subgoal = route.subgoal(perception.memory, state.x, state.y, goal_odom, now) \
                        if follows_route else goal_odom
                    ms["route"] = (time.perf_counter() - t0) * 1e3
                    t0 = time.perf_counter()
                    obs = perception.observe(state, scan, goal_xy=subgoal)
                    ms["perception"] = (time.perf_counter() - t0) * 1e3
                    if problem is None and not observation_is_finite(obs):
                        problem = "nonfinite_observation"
                    if problem is None:
                        t0 = time.perf_counter()
                        decision = context.update(obs)
                        holonomic = plans_holonomic(planning_mode, decision)
                        if hold is not None and hold.still_valid(elapsed, holonomic, obs, planner, policy):
                            chosen, mode = hold.command.copy(), hold.mode   # mid-step: keep the decision
                        elif policy:
                            ms["plan"] = (time.perf_counter() - t0) * 1e3
                            t0 = time.perf_counter()
                            chosen = clip_to_limits(scorer.act(obs), ctl)
                            ms["score"] = (time.perf_counter() - t0) * 1e3
                            mode = "policy"
                        else:
                            candidates = planner.plan(obs, command, holonomic)
                            ms["plan"] = (time.perf_counter() - t0) * 1e3
                            t0 = time.perf_counter()
                            scores = scorer.score(obs, candidates)
                            ms["score"] = (time.perf_counter() - t0) * 1e3
                            n_candidates = len(candidates)
                            index = best_index(scores)
                            if index is None:
                                problem = "nonfinite_scores"
                            else:
                                chosen = candidates[index].astype(np.float64)
                                best_score = float(np.asarray(scores).reshape(-1)[index])
                                mode = "holonomic" if holonomic else "nonholonomic"
                                if last_holonomic is not None and holonomic != last_holonomic:
                                    mode_switches += 1
                                last_holonomic = holonomic
                        if ms["score"] is not None:
                            scorer_ms.append(ms["score"])
                            hold = HeldDecision(chosen.copy(), mode, holonomic, elapsed + ctl.decision_period_s)
                        rescue = recovery.update(now, state, command, obs, planner, perception.memory, route)
                        if rescue is not None:
                            chosen, mode, hold = rescue, "recovery", None
                if problem is not None:
                    hold = None         # after any stop, decide afresh
                sent, reason = safety.filter(chosen, problem)
                if reason is not None:
                    mode = "stopped"
                    safety_stops[reason] = safety_stops.get(reason, 0) + 1
                try:
                    backend.send_velocity(float(sent[0]), float(sent[1]), float(sent[2]), ctl.command_duration_s)
                except BackendError as exc:
                    outcome, message = "error", str(exc)
                    break
                command = sent
                modes.append(mode)
                ticks += 1
                if mode in ("holonomic", "nonholonomic", "policy") and np.all(np.abs(sent) < FREEZE_SPEED):
                    frozen_ticks += 1
                tick_ms.append((time.perf_counter() - tick_begin) * 1e3)
                runlog.write({
                    "type": "tick", "tick": ticks, "t": elapsed, "x": pose[0], "y": pose[1], "yaw": pose[2],
                    "v": [state.vx, state.vy, state.wz], "current_a": state.battery_current_a,
                    "cmd": sent, "mode": mode, "condition": decision.condition if decision else None,
                    "stability_norm": decision.stability_norm if decision else None,
                    "intensity_fraction": decision.intensity_fraction if decision else None,
                    "score": best_score, "candidates": n_candidates, "safety": reason,
                    "subgoal": list(to_frame((subgoal[0], subgoal[1], 0.0))[:2]) if subgoal is not None else None,
                    "ms": {**ms, "tick": tick_ms[-1]},
                })
                next_t += period
                delay = next_t - backend.now()
                if delay > 0:
                    backend.sleep(delay)
                else:
                    next_t = backend.now()  # overran: do not try to catch up with a burst of ticks
    finally:
        try:
            backend.stop()
        except BackendError as exc:  # the robot may already be gone; the user hears it in the message
            message = (message + "; " if message else "") + f"stop failed: {exc}"
            if outcome is None:
                outcome = "error"
        if outcome is None:  # an exception is propagating (a scorer bug): the log says so, then it propagates
            runlog.write({"type": "result", "outcome": "error", "message": "aborted by an exception", "ticks": ticks})
            runlog.close()

    xy = np.asarray(trajectory, dtype=np.float64).reshape(-1, 2)
    straight = math.hypot(goal_xy[0] - start_xy[0], goal_xy[1] - start_xy[1])
    length = path_length(xy)
    elapsed_total = (backend_now_safe(backend) - t_start) if math.isfinite(t_start) else 0.0
    result = TrialResult(
        outcome=outcome, time_s=float(elapsed_total), path_length_m=length,
        normalized_path_length=length / straight if straight > 0 else math.nan,
        mean_current_a=float(np.mean(currents)) if currents else math.nan,
        mode_switches=mode_switches, trajectory=xy, modes=modes, scorer_ms=scorer_ms, tick_ms=tick_ms,
        message=message, scorer=getattr(scorer, "name", ""), goal_xy=tuple(goal_xy), start_xy=tuple(start_xy),
        final_goal_distance_m=goal_distance, ticks=ticks, recoveries=recovery.count, safety_stops=safety_stops,
        freezing_fraction=frozen_ticks / ticks if ticks else math.nan,
        log_path=str(runlog.path) if runlog.path else None,
        route=np.array([to_frame((x, y, 0.0))[:2] for x, y in route.path]).reshape(-1, 2)
        if math.isfinite(t_start) else np.empty((0, 2)))
    if plot and runlog.path is not None and len(xy):
        try:
            from spot_vapor.control.plot import plot_trajectory

            png = runlog.stem_path.with_suffix(".png")
            plot_trajectory(png, result, world)
            result.plot_path = str(png)
        except Exception as exc:  # a plot must never hide the outcome
            log.warning("trajectory plot failed: %s", exc)
    runlog.write({"type": "result", **result.summary()})
    runlog.close()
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
