"""The motion: ``Motion``, a whole motion file (DEFINE, START_POSE, SEQs, PLAY), validated on
creation (``validate``), with its playing (``keyframes``) and its via-point edits.

The semantics are those of the ``sim.motion`` package docstring. Its parts are
``sim.motion.sequence``'s, the flattening ``sim.motion.keyframes``', the checks
``sim.motion.validation``'s and the edits ``sim.motion.edits``'.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from sim.motion.edits import point_added, point_changed, point_removed
from sim.motion.errors import _error, _quote
from sim.motion.keyframes import Keyframes, Played, _initial_pose, flatten, timeline
from sim.motion.sequence import JointPose, PlayItem, Sequence, _known_ids, _value, play_order
from sim.motion.validation import check_motion
from sim.robots import DEFAULT_ROBOT, robot_spec


@dataclass(frozen=True)
class Motion:
    """A whole motion file: DEFINEd joints, optional START_POSE, SEQs and optional PLAY order.
    Validated on creation.

    Attributes:
        joints: DEFINEd joint names (of the robot's joint table), in DEFINE number order.
        sequences: The SEQs in document order.
        play: PLAY items in order, or ``None`` if the file has no PLAY (each SEQ plays once).
        source: Where the motion came from, used in error messages (not part of equality).
        start_pose: Keyword only. The START_POSE: joint name -> value [rad], the pose at t = 0
            (and during the settle before the motion) for the joints it names; the others keep
            the initial pose. Stored as a read-only ``JointPose``, or ``None`` if the motion has
            no START_POSE (an empty mapping is stored as ``None``).
        robot: Keyword only. The robot the motion is for (``sim.robots``; GLOBAL_DEF's
            optional ``robot`` attribute; absent means ``"qrio"``). Joints and limits are
            checked against its joint table.
        interp: Keyword only. The interpolation the motion is meant to be played with
            (``sim.interpolate.METHODS``; GLOBAL_DEF's optional ``interp`` attribute), or None
            (the run's choice: ``simple`` by default). A motion read from a Webots ``.motion``
            file records ``"linear"``: it plays as Webots plays it.
    """

    joints: tuple[str, ...]
    sequences: tuple[Sequence, ...]
    play: tuple[PlayItem, ...] | None = None
    source: str = field(default="<motion>", compare=False, repr=False)
    start_pose: Mapping[str, float | None] | None = field(default=None, kw_only=True)
    robot: str = field(default=DEFAULT_ROBOT, kw_only=True)
    interp: str | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        try:
            robot_spec(self.robot)
        except ValueError as exc:
            raise _error(self.source, str(exc), part="GLOBAL_DEF") from None
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "sequences", tuple(self.sequences))
        if self.play is not None:
            object.__setattr__(self, "play", tuple(self.play))
        if self.start_pose is not None:
            object.__setattr__(self, "start_pose", _joint_pose(self.start_pose, self.source))
        validate(self, source=self.source)

    def play_order(self) -> list[PlayItem]:
        """The PLAY items, or one item per SEQ in document order if there is no PLAY."""
        return play_order(self.sequences, self.play)

    def sequence(self, id: str) -> Sequence:
        """The SEQ with this id. Raises MotionError if there is none."""
        for seq in self.sequences:
            if seq.id == id:
                return seq
        raise _error(self.source, f"no such SEQ (known: {_known_ids(self.sequences)})", seq=id)

    def _timeline(self) -> Iterator[Played]:
        """Yield (SEQ, repeat index, t_start [s], t_end [s]) for every played SEQ."""
        return timeline(self.sequences, self.play_order())

    def duration(self) -> float:
        """Total played time [s]: the absolute time of the last via point (0.0 if none plays).

        The timing does not depend on the pose, so the result equals ``keyframes(q0).times[-1]``
        exactly, for any initial pose ``q0``.
        """
        t_end = 0.0
        for _seq, _r, _t0, t_end in self._timeline():  # noqa: B007  (the last one's end)
            pass
        return t_end

    def keyframes(self, initial: Any) -> Keyframes:
        """Flatten the played motion to absolute via points (the interpolator's input).

        Args:
            initial: Initial pose [rad], shape (n,), in the robot's joint-table order, finite. It is not
                checked against the limits, because a simulated pose may sit slightly outside them.
                The joints of the START_POSE (if any) are set to its values in row 0.

        Returns:
            Keyframes of m = 1 + (played via points) rows.
        """
        index = robot_spec(self.robot).index
        q0 = _initial_pose(initial, self.source, len(index))
        return flatten(list(self._timeline()), self.sequences, self.start_pose, index, q0)

    def with_sequence(self, seq: Sequence) -> Motion:
        """A new Motion with ``seq`` replacing the SEQ of the same id, or appended if new.

        An appended SEQ is not added to an explicit PLAY.
        """
        if not isinstance(seq, Sequence):
            raise TypeError(f"with_sequence needs a Sequence, got {type(seq).__name__}")
        seqs = list(self.sequences)
        for i, old in enumerate(seqs):
            if old.id == seq.id:
                seqs[i] = seq
                break
        else:
            seqs.append(seq)
        return Motion(self.joints, tuple(seqs), self.play, source=self.source,
                      start_pose=self.start_pose, robot=self.robot, interp=self.interp)

    def with_point(
        self,
        seq: str,
        joint: str | None,
        index: int,
        *,
        value: float | None = None,
        time: float | None = None,
        uncommanded: bool = False,
    ) -> Motion:
        """A new, validated Motion with one via point changed.

        Args:
            seq: SEQ id.
            joint: Joint whose value changes. It must be named in the SEQ. It may be ``None``
                when only ``time`` is given.
            index: 0-based via point index.
            value: New value [rad] for ``joint`` at via point ``index``.
            time: New time [s] from the SEQ start for via point ``index``. The times are shared
                by all the SEQ's joints, and the SEQ becomes ``explicit``.
            uncommanded: Make ``joint``'s value at via point ``index`` a ``*`` (not commanded;
                not with ``value``).

        Raises:
            MotionError: unknown SEQ or joint, bad index, or a result that fails validation
                (the same messages as reading, e.g. a value outside the limits or times that are
                not increasing).
        """
        old = self.sequence(seq)
        return self.with_sequence(point_changed(old, joint, index, value=value, time=time,
                                                uncommanded=uncommanded, robot=self.robot,
                                                source=self.source))

    def with_point_added(self, seq: str, time: float) -> Motion:
        """A new, validated Motion with a via point inserted into SEQ ``seq`` at ``time``.

        Args:
            seq: SEQ id.
            time: Time of the new via point from the SEQ start [s]; > 0 and not equal to an
                existing via point's time. Each joint's value there is linear between the
                neighbouring via points (held before the first and after the last), so the
                edit starts from the curve the points draw; the values are then edited as usual.
                Next to a ``*`` the new value is a ``*`` too, which plays the same.

        Raises:
            MotionError: unknown SEQ, a time that is not a finite number > 0, or one that
                coincides with an existing via point.
        """
        return self.with_sequence(point_added(self.sequence(seq), time, self.source))

    def without_point(self, seq: str, index: int) -> Motion:
        """A new, validated Motion with via point ``index`` (0-based) of SEQ ``seq`` removed
        from every joint of the SEQ.

        Raises:
            MotionError: unknown SEQ, a bad index, or the SEQ's last via point (a SEQ needs one).
        """
        return self.with_sequence(point_removed(self.sequence(seq), index, self.source))


def validate(motion: Motion, *, source: str = "<motion>") -> None:
    """Check a Motion against the semantics in the ``sim.motion`` package docstring
    (``sim.motion.validation.check_motion`` on its parts).

    Raises:
        MotionError: the first problem found, as one line naming ``source``, the SEQ and the joint.
    """
    if not isinstance(motion, Motion):
        raise TypeError(f"validate needs a Motion, got {type(motion).__name__}")
    check_motion(motion.joints, motion.sequences, motion.play, start_pose=motion.start_pose,
                 robot=motion.robot, interp=motion.interp, source=source)


def _joint_pose(pose: object, source: str) -> JointPose | None:
    """A START_POSE as a read-only JointPose (None if it names no joint). Values must be numbers;
    the joints and values are checked by ``validate``."""
    if not isinstance(pose, Mapping):
        raise _error(source, "start_pose must map joint names to values [rad], got "
                     f"{type(pose).__name__}", part="START_POSE")
    values: dict[Any, float | None] = {}
    for name, value in pose.items():
        try:
            values[name] = _value(value)
        except (TypeError, ValueError):
            raise _error(source, f"value {_quote(value)} is not a number", part="START_POSE",
                         joint=str(name)) from None
    return JointPose(values) if values else None
