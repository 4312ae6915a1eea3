"""Open-loop stepping in C: ``mujoco.rollout`` in chunks, the state and sensors of every step kept.

A run whose servo targets are all known before it starts needs no Python in its 1 ms loop. This
steps it chunk by chunk (the caller looks at each chunk: a fall, a live frame) and is
bit-identical to a Python ``mj_step`` loop: the solver's warm start is carried from chunk to
chunk (without it the state differs from the first step, ``../shared/notes/measurements.md``).

Rollout stops silently at MuJoCo's first warning and repeats the last state; each chunk is
checked for that and for non-finite numbers, raising :class:`sim.errors.Diverged`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from sim.errors import Diverged

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
"""What a recorded state row holds: time, qpos, qvel, act (and plugin state)."""

CHUNK_STEPS = 250
"""Steps per chunk [1 ms steps]: a fall is seen within 0.25 s of simulated time and a live view
gets a frame about every 5-10 ms of wall time; the per-chunk overhead is ~0.1 us a step."""


@dataclass(frozen=True)
class Chunk:
    """The recorded steps ``start .. start + n - 1`` of a run.

    Attributes:
        start: Index of the chunk's first step in the run.
        time: (n,) simulation time after each step [s].
        qpos: (n, nq) the state at each step's start (before it).
        qpos_end: (nq,) the state after the chunk's last step.
        sensordata: (n, nsensordata) the sensors, evaluated at each step's start.
        state_end: (nstate,) the full ``STATE`` after the chunk's last step.
        warmstart_end: (nv,) the solver's warm start then (with ``state_end``, what it takes to
            step on from there bit for bit).
    """

    start: int
    time: np.ndarray
    qpos: np.ndarray
    qpos_end: np.ndarray
    sensordata: np.ndarray
    state_end: np.ndarray
    warmstart_end: np.ndarray


def state_of(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(nstate,) ``data``'s ``STATE``."""
    out = np.empty(mujoco.mj_stateSize(model, STATE))
    mujoco.mj_getState(model, data, out, STATE)
    return out


def chunks(model: mujoco.MjModel, data: mujoco.MjData, ctrl: np.ndarray, *,
           xfrc: Callable[[int, int], np.ndarray] | None = None, chunk: int = CHUNK_STEPS,
           scratch: mujoco.MjData | None = None, times: np.ndarray | None = None,
           stops: Iterable[int] = ()) -> Iterator[Chunk]:
    """Step ``model`` from ``data``'s state with the controls ``ctrl``, one chunk at a time.

    Args:
        model: The model (its options, e.g. ``opt.wind``, as they are now).
        data: The starting state (time, qpos, qvel, act, warm start); not changed.
        ctrl: (steps, nu) the control of each step.
        xfrc: ``xfrc(start, stop)`` -> (stop - start, nbody, 6) the ``xfrc_applied`` of those
            steps (winds, pushes), or None: zero.
        chunk: Steps per chunk.
        scratch: MjData rollout steps in (made if None); after each chunk it holds the state
            after the chunk's last step.
        times: (steps,) the run's own time of each step [s], for the divergence's message
            (None: the simulation time).
        stops: Steps after which a chunk must end as well (where the caller wants the full
            state: ``Chunk.state_end``).

    Yields:
        :class:`Chunk` after chunk; the caller may stop early (a fall).

    Raises:
        Diverged: at a MuJoCo warning or a non-finite state, naming the time.
    """
    ctrl = np.ascontiguousarray(ctrl, dtype=float)
    steps, nu = ctrl.shape
    if nu != model.nu:
        raise ValueError(f"ctrl has {nu} columns, the model {model.nu} actuators")
    spec = mujoco.mjtState.mjSTATE_CTRL
    if xfrc is not None:
        spec = spec | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    d = scratch if scratch is not None else mujoco.MjData(model)
    state = state_of(model, data)
    warm = data.qacc_warmstart.copy()
    nq = model.nq
    ends = sorted({int(s) + 1 for s in stops if 0 <= int(s) < steps})
    start = 0
    while start < steps:
        stop = _chunk_stop(start, min(steps, start + chunk), ends)
        control = ctrl[start:stop]
        if xfrc is not None:
            control = np.hstack((control, np.asarray(xfrc(start, stop), dtype=float).reshape(stop - start, -1)))
        st, sd = mj_rollout.rollout(model, d, state[None], control[None], control_spec=spec,
                                    initial_warmstart=warm[None])
        st, sd = st[0], sd[0]
        _check(d, st, state, start, times)
        qpos = np.empty((stop - start, nq))
        qpos[0] = state[1:1 + nq]
        qpos[1:] = st[:-1, 1:1 + nq]
        state = st[-1].copy()
        warm = d.qacc_warmstart.copy()
        yield Chunk(start=start, time=st[:, 0].copy(), qpos=qpos, qpos_end=st[-1, 1:1 + nq].copy(),
                    sensordata=sd, state_end=state, warmstart_end=warm)
        start = stop


def _chunk_stop(start: int, stop: int, ends: list[int]) -> int:
    """Where the chunk from ``start`` ends: at ``stop`` (the chunk's size), or earlier at the first
    of ``ends`` (sorted steps where a chunk must end; those passed are dropped from it)."""
    while ends and ends[0] <= start:
        ends.pop(0)
    if ends and ends[0] < stop:
        stop = ends[0]
    return stop


def _check(d: mujoco.MjData, st: np.ndarray, state: np.ndarray, start: int, times: np.ndarray | None) -> None:
    """Raise Diverged, naming the time, if the chunk from ``start`` (its states ``st``, begun from
    ``state``) met a warning or a non-finite number."""
    bad = _first_bad(d, st)
    if bad is not None:
        at = times[start + bad] if times is not None else (state[0] if bad == 0 else st[bad - 1, 0])
        raise Diverged(f"simulation diverged at t = {at:.3f} s (non-finite acceleration)")


def _first_bad(d: mujoco.MjData, states: np.ndarray) -> int | None:
    """The chunk's first bad step (rollout met a warning there and repeated the last state, or a
    number is not finite), None if all are good."""
    finite = np.isfinite(states).all(axis=1)
    if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0 and finite.all():
        return None
    frozen = np.flatnonzero(np.diff(states[:, 0]) <= 0.0) + 1
    rows = np.flatnonzero(~finite)
    return min(frozen[:1].tolist() + rows[:1].tolist(), default=0)
