"""The session: the loaded motion, the environment, the correction settings, and the jobs it runs.

Plain Python, no web: the API routers and the browser view both drive one ``Session``.

* ``Environment``: wind vector (world frame), wind ``mode`` (``"force"``: a constant force [N]
  on the trunk's centre of mass; ``"aero"``: MuJoCo's fluid model, the vector being the air's
  velocity [m/s] on every link, ``sim.runner.RunConfig``) and ground ``slope`` [rad], downhill
  positive along +x.
* ``CorrectionSettings``: the joints used for correction (Table 3.3 names), ``alpha`` in (0, 1]
  (the fraction of the correction applied per iteration), ``zeta`` >= 0 [m] (below this |dp| the
  full correction is applied), ``iterations`` 1..50 (the loop's limit), ``interp`` (one of
  ``sim.interpolate.METHODS``) and ``jacobian`` (one of ``JACOBIAN_MODES``).

Both are frozen dataclasses validated on creation; ``with_changes`` applies a partial update
(a mapping of field -> value) and raises ``InvalidInput`` naming the field. The session saves its
state to the workspace (``session.json``) after every change, so it survives a restart.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from sim.interpolate import METHODS
from sim.joints import BY_NAME, JOINT_NAMES

from app import kinds
from app.errors import InvalidInput, KindUnavailable, NotFound
from app.jobs import JobManager, JobRequest
from app.storage import Storage, check_name

WIND_MODES: tuple[str, ...] = ("force", "aero")
JACOBIAN_MODES: tuple[str, ...] = ("table-analytic", "table-rollout", "online-analytic",
                                   "online-rollout")
MAX_WIND_N = 1000.0
"""Largest wind component accepted [N] (the robot weighs 62.5 N)."""
MAX_SLOPE_RAD = 0.3
"""Largest ground slope accepted [rad] (``sim.runner.RunConfig``'s limit)."""
MAX_ITERATIONS = 50
DEFAULT_MOTION = "stand"


def _bare(label: str) -> str:
    """``"environment.wind[0]"`` -> ``"wind"``: the field name of a message label."""
    return label.rsplit(".", 1)[-1].split("[", 1)[0]


def _number(value: Any, label: str) -> float:
    """A finite real number (bool is not a number here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInput(f"{label}: must be a number, got {value!r}", field=_bare(label))
    number = float(value)
    if not math.isfinite(number):
        raise InvalidInput(f"{label}: must be finite, got {value!r}", field=_bare(label))
    return number


def _choice(value: Any, choices: tuple[str, ...], label: str) -> str:
    if not isinstance(value, str) or value not in choices:
        raise InvalidInput(f"{label}: unknown value {value!r}; choose one of {', '.join(choices)}",
                           field=_bare(label))
    return value


def _with_changes(obj: Any, changes: Mapping[str, Any], section: str) -> Any:
    names = {f.name for f in fields(obj)}
    unknown = sorted(set(changes) - names)
    if unknown:
        raise InvalidInput(f"{section}.{unknown[0]}: unknown field (known: {', '.join(sorted(names))})",
                           field=unknown[0])
    return replace(obj, **dict(changes))


@dataclass(frozen=True)
class Environment:
    """Where the robot plays: wind [N] (world frame), wind mode, ground slope [rad]."""

    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mode: str = "force"
    slope: float = 0.0

    def __post_init__(self) -> None:
        wind = self.wind
        if isinstance(wind, (str, bytes)) or not hasattr(wind, "__len__") or len(wind) != 3:
            raise InvalidInput(f"environment.wind: must be 3 numbers [N] (fx, fy, fz), got {wind!r}",
                               field="wind")
        values = tuple(_number(w, f"environment.wind[{i}]") for i, w in enumerate(wind))
        for i, w in enumerate(values):
            if abs(w) > MAX_WIND_N:
                raise InvalidInput(f"environment.wind[{i}]: {w!r} N is beyond +-{MAX_WIND_N} N",
                                   field="wind")
        object.__setattr__(self, "wind", values)
        _choice(self.mode, WIND_MODES, "environment.mode")
        slope = _number(self.slope, "environment.slope")
        if abs(slope) > MAX_SLOPE_RAD:
            raise InvalidInput(f"environment.slope: {slope!r} rad is beyond +-{MAX_SLOPE_RAD} rad",
                               field="slope")
        object.__setattr__(self, "slope", slope)

    def with_changes(self, changes: Mapping[str, Any]) -> Environment:
        return _with_changes(self, changes, "environment")

    def to_dict(self) -> dict[str, Any]:
        return {"wind": list(self.wind), "mode": self.mode, "slope": self.slope}


@dataclass(frozen=True)
class CorrectionSettings:
    """Settings of the counterbalance loop (thesis section 4.4)."""

    joints: tuple[str, ...] = ("back_1", "back_2")
    alpha: float = 0.5
    zeta: float = 0.005
    iterations: int = 5
    interp: str = "simple"
    jacobian: str = "table-analytic"

    def __post_init__(self) -> None:
        joints = self.joints
        if isinstance(joints, (str, bytes)) or not hasattr(joints, "__iter__"):
            raise InvalidInput(f"settings.joints: must be a list of joint names, got {joints!r}",
                               field="joints")
        joints = tuple(joints)
        if not joints:
            raise InvalidInput("settings.joints: choose at least one joint for correction",
                               field="joints")
        for name in joints:
            if not isinstance(name, str) or name not in BY_NAME:
                raise InvalidInput(f"settings.joints: unknown joint {name!r} (valid names are those "
                                   f"of Table 3.3: {', '.join(JOINT_NAMES[:4])}, ...)", field="joints")
        if len(set(joints)) != len(joints):
            raise InvalidInput("settings.joints: a joint is listed twice", field="joints")
        object.__setattr__(self, "joints", joints)
        alpha = _number(self.alpha, "settings.alpha")
        if not 0.0 < alpha <= 1.0:
            raise InvalidInput(f"settings.alpha: must be in (0, 1], got {alpha!r}", field="alpha")
        object.__setattr__(self, "alpha", alpha)
        zeta = _number(self.zeta, "settings.zeta")
        if zeta < 0.0:
            raise InvalidInput(f"settings.zeta: must be >= 0 [m], got {zeta!r}", field="zeta")
        object.__setattr__(self, "zeta", zeta)
        it = self.iterations
        if isinstance(it, bool) or not isinstance(it, int) or not 1 <= it <= MAX_ITERATIONS:
            raise InvalidInput(f"settings.iterations: must be an integer 1..{MAX_ITERATIONS}, "
                               f"got {it!r}", field="iterations")
        _choice(self.interp, METHODS, "settings.interp")
        _choice(self.jacobian, jacobian_modes(), "settings.jacobian")

    def with_changes(self, changes: Mapping[str, Any]) -> CorrectionSettings:
        return _with_changes(self, changes, "settings")

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["joints"] = list(self.joints)
        return out


def jacobian_modes() -> tuple[str, ...]:
    """The Jacobian modes: ``sim.counterbalance.JACOBIAN_MODES`` once it exists, else ours."""
    modes = kinds.sim_attribute("sim.counterbalance", "JACOBIAN_MODES")
    if isinstance(modes, (tuple, list)) and modes and all(isinstance(m, str) for m in modes):
        return tuple(modes)
    return JACOBIAN_MODES


class Session:
    """One user's working state and the jobs it runs.

    Args:
        storage: The workspace (motions, history, session state).
        jobs: The job manager; one is made on ``storage`` if not given.
    """

    def __init__(self, storage: Storage, jobs: JobManager | None = None) -> None:
        self.storage = storage
        self.jobs = jobs if jobs is not None else JobManager(storage)
        self._lock = threading.RLock()
        state = storage.load_session_state()
        self._motion = DEFAULT_MOTION
        self._environment = Environment()
        self._settings = CorrectionSettings()
        try:  # a state file from an older version or edited by hand falls back to the defaults
            self._environment = Environment().with_changes(state.get("environment", {}))
        except (InvalidInput, TypeError):
            pass
        try:
            self._settings = CorrectionSettings().with_changes(state.get("settings", {}))
        except (InvalidInput, TypeError):
            pass
        motion = state.get("motion")
        if isinstance(motion, str):
            try:
                if storage.exists(motion):
                    self._motion = motion
            except InvalidInput:
                pass

    # -- lifecycle ------------------------------------------------------------------------------

    def start(self, *, warm: bool = False) -> None:
        """Claim the workspace and start the job manager (``warm``: start the worker now)."""
        self.storage.acquire()
        self.jobs.start(warm=warm)

    def close(self) -> None:
        self.jobs.close()
        self.storage.release()

    # -- state ----------------------------------------------------------------------------------

    @property
    def motion(self) -> str:
        return self._motion

    @property
    def environment(self) -> Environment:
        return self._environment

    @property
    def settings(self) -> CorrectionSettings:
        return self._settings

    def load_motion(self, name: str) -> str:
        """Make ``name`` the session's motion. Raises InvalidInput / NotFound."""
        check_name(name, field="motion")
        if not self.storage.exists(name):
            raise NotFound(f"motion {name!r} not found")
        with self._lock:
            self._motion = name
            self._save()
        return name

    def set_environment(self, changes: Mapping[str, Any]) -> Environment:
        """Apply a partial update (fields not given keep their values)."""
        with self._lock:
            self._environment = self._environment.with_changes(changes)
            self._save()
            return self._environment

    def set_settings(self, changes: Mapping[str, Any]) -> CorrectionSettings:
        """Apply a partial update (fields not given keep their values)."""
        with self._lock:
            self._settings = self._settings.with_changes(changes)
            self._save()
            return self._settings

    def to_dict(self) -> dict[str, Any]:
        return {"motion": self._motion, "environment": self._environment.to_dict(),
                "settings": self._settings.to_dict()}

    def _save(self) -> None:
        self.storage.save_session_state(self.to_dict())

    # -- jobs -----------------------------------------------------------------------------------

    def submit(self, kind: str, *, motion: str | None = None, preset: str | None = None,
               environment: Mapping[str, Any] | None = None,
               settings: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Queue a job and return its snapshot (``state`` queued).

        Args:
            kind: One of ``kinds.KINDS``.
            motion: Motion name; the session's motion if None. The job plays the motion as it is
                now (its XML is copied into the job's folder).
            preset: Experiment preset (required for ``experiment`` jobs).
            environment, settings: Overrides for this job only, on top of the session's.

        Raises:
            InvalidInput / KindUnavailable (422), NotFound (404), QueueFull (429).
        """
        spec = kinds.KINDS.get(kind) if isinstance(kind, str) else None
        if spec is None:
            raise InvalidInput(f"kind: unknown job kind {kind!r}; choose one of "
                               f"{', '.join(kinds.KINDS)}", field="kind")
        reason = kinds.unavailable_reason(kind)
        if reason is not None:
            raise KindUnavailable(f"job kind {kind!r} is not available yet ({reason})", field="kind")
        env = self._environment.with_changes(environment or {})
        cfg = self._settings.with_changes(settings or {})
        if env.mode != "force" and not kinds.wind_mode_available(env.mode):
            raise KindUnavailable(f"environment.mode: wind mode {env.mode!r} is not available yet "
                                  "(sim.runner.RunConfig has no wind_mode)", field="mode")
        if spec.needs_preset:
            if not isinstance(preset, str) or not preset:
                raise InvalidInput(f"preset: {kind} jobs need a preset", field="preset")
            presets = kinds.presets()
            if presets is not None and preset not in presets:
                raise InvalidInput(f"preset: unknown preset {preset!r}; choose one of "
                                   f"{', '.join(presets)}", field="preset")
        elif preset is not None:
            raise InvalidInput(f"preset: only experiment jobs take a preset, not {kind} jobs",
                               field="preset")
        name = self._motion if motion is None else check_name(motion, field="motion")
        stored = self.storage.read_motion(name)
        request = JobRequest(kind=kind, motion=name, motion_xml=stored.raw, preset=preset,
                             environment=env.to_dict(), settings=cfg.to_dict())
        return self.jobs.submit(request)
