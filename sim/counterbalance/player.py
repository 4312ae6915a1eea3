"""The loop's runs (``sim.counterbalance.loop``): trajectories played on one loaded robot, each
with an ``Observer`` watching it, on the engine the run needs (the per-step engine when it
commands or feels the air; else the rollout engine, the observer replaying it afterwards)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from sim.counterbalance.config import CorrectionConfig
from sim.counterbalance.jacobian_source import JacobianSource
from sim.counterbalance.jacobian_table import JacobianTable
from sim.counterbalance.observer import Observer
from sim.engine.batch import default_threads
from sim.interpolate import Trajectory
from sim.jacobian import JacobianSetup
from sim.runner import Monitor, RunConfig, RunResult, run, sample_targets


class Player:
    """Plays trajectories on one loaded robot with an ``Observer`` watching each run."""

    def __init__(self, config: RunConfig | None, settings: CorrectionConfig | None, monitor: Monitor | None,
                 robot: str | None = None) -> None:
        self.settings = settings = settings or CorrectionConfig()
        self.config = config = config or RunConfig(interp=settings.interp)
        if config.interp != settings.interp:
            raise ValueError(f"the run's interpolation {config.interp!r} is not the settings' "
                             f"{settings.interp!r}")
        self.monitor = monitor
        self.robot = config.world(robot)
        self.dt = float(self.robot.model.opt.timestep)
        self.setup = JacobianSetup.create(self.robot.model, settings.joints, self.robot.spec)

    def play(self, trajectory: Trajectory, *, learn: bool, live: bool = False, alpha: float | None = None,
             table: JacobianTable | None = None) -> tuple[RunResult, Observer]:
        t, q_t = sample_targets(trajectory, self.config, self.dt)
        obs = Observer(JacobianSource(self.robot, self.setup, self.settings, q_t), self.robot, self.setup,
                       self.settings, learn=learn, dt=self.dt, live=live, alpha=alpha, table=table)
        aero = self.config.wind_mode == "aero" and any(v != 0.0 for v in self.config.wind)
        if live or aero:  # closed loop, or the air's forces: the per-step engine
            result = run(None, self.config, controller=obs, robot=self.robot, targets=(t, q_t),
                         monitor=self.monitor)
            return result, obs
        # open loop: the rollout engine, the observer afterwards
        if self.settings.source == "analytic":
            result = run(None, self.config, robot=self.robot, targets=(t, q_t), monitor=self.monitor)
            obs.replay(result)
            return result, obs
        # rollout Jacobians: the run keeps its state where J is wanted, then every horizon at once
        wanted = obs.jacobian_steps(len(t))
        if not self.settings.table:  # online: J at the flagged steps, known once the run is seen
            first = run(None, self.config, robot=self.robot, targets=(t, q_t))
            wanted = obs.jacobian_steps(len(t), np.flatnonzero(first.trace.flag))
        result = run(None, self.config, robot=self.robot, targets=(t, q_t), monitor=self.monitor,
                     snapshots=wanted)
        xfrc = np.zeros((self.robot.model.nbody, 6))
        xfrc[self.robot.trunk, :3] = self.config.wind
        obs.replay(result, obs.source.batch(result.states, xfrc, threads=default_threads()))
        return result, obs

    def play_all(self, trajectories: list[Trajectory], *, learn: bool) -> list[tuple[RunResult, Observer]]:
        """:meth:`play` of each trajectory (open loop), side by side on the cores when nothing
        watches the runs: the results are those of playing them one by one (deterministic
        physics; the runs only read the shared model). A run in the "aero" wind mode writes the
        model's ``opt.wind`` and ``opt.density`` for its duration and restores them after, so
        those runs are played one by one: side by side, one run's restore switched the air off
        under another (the robustness suite's aero cases differed from run to run)."""
        threads = min(default_threads(), len(trajectories))
        aero = self.config.wind_mode == "aero" and any(v != 0.0 for v in self.config.wind)
        if self.monitor is not None or threads < 2 or aero:  # a monitor sees the runs in order
            return [self.play(t, learn=learn) for t in trajectories]
        with ThreadPoolExecutor(max_workers=threads) as pool:
            return list(pool.map(lambda t: self.play(t, learn=learn), trajectories))
