"""Motion files (thesis Figure 4.1): read, validate, write, and flatten to absolute via points.

File format (XML, UTF-8)::

    <GLOBAL_DEF>
      <DEFINE>
        <JOINT_DEF number="0"> back_1 </JOINT_DEF> ...
      </DEFINE>
      <START_POSE> <JOINT id="left_knee"> 0.05 </JOINT> ... </START_POSE>  (optional)
      <MOTION_DEF>
        <SEQ id="FIRST_STEP" comment="Start from standing; right leg forward">
          <JOINT id="left_knee"> 0.2 0.15 0 </JOINT> ...
          <TIME_DEF type="interval"> 0.512 </TIME_DEF>
        </SEQ> ...
      </MOTION_DEF>
      <PLAY> <ITEM seq="FIRST_STEP" repeat="1"/> ... </PLAY>     (optional)
    </GLOBAL_DEF>

Semantics (the reference for users of this module):

* Units: times in seconds [s], joint values in radians [rad].
* GLOBAL_DEF may name its robot: ``<GLOBAL_DEF robot="hoap2">`` (optional; a plain Figure 4.1
  reader ignores it; absent means ``"qrio"``; ``sim.robots.ROBOT_NAMES``). Joint names and limits
  below are that robot's (QRIO's are Table 3.3's); ``Motion.robot`` keeps it, and a file is
  written with the attribute only for another robot than QRIO. ``parse_motion(..., robot=R)``
  reads a file that names none as R's (so a QRIO file given to HOAP-2 is refused naming the
  first joint HOAP-2 lacks).
* DEFINE lists the joints the file uses: the robot's joint names (QRIO: ``sim.robots.qrio.table.JOINT_NAMES``), each with
  a unique non-negative integer ``number``. ``Motion.joints`` keeps them in ``number`` order.
* A JOINT ``id`` names a DEFINEd joint, either by name or by its DEFINE number. Files are always
  written with names, and with numbers 0..n-1.
* START_POSE (optional; a plain Figure 4.1 reader ignores it; written after DEFINE) holds JOINTs
  of one value each, each joint at most once. It is the pose at t = 0, and during the settle
  before the motion, for the joints it names; the others keep the robot's initial pose.
  ``Motion.start_pose`` is ``None`` without it.
* A SEQ has k >= 1 via points. Each of its JOINTs holds exactly k values. TIME_DEF gives their
  times, counted from the start of the SEQ:
  - ``type="explicit"``: k times, strictly increasing, the first > 0;
  - ``type="interval"``: one value d (times d, 2d, ..., kd) or k durations, each > 0 (the times
    are their running sums).
* Values (in SEQs and START_POSE) must be finite and within the joint's Table 3.3 limits
  (``BY_NAME[name].lower/upper``, inclusive), or ``*``: Webots' "not commanded" (None in the
  model). Under ``linear`` playback (``sim.interpolate``) a ``*`` leaves the joint's target where
  it was, as Webots does; the other interpolations pass through the value the joint holds there
  (``Keyframes.q``; ``Keyframes.commanded`` marks the ``*``).
* GLOBAL_DEF may record the interpolation the motion plays with: ``interp="linear"`` (one of
  ``sim.interpolate.METHODS``; ``Motion.interp``; absent: the run's choice, ``simple`` by
  default). A motion read from a Webots ``.motion`` file records ``linear``.
* Playing: the first played SEQ starts at t = 0 from the start pose (the initial pose with the
  START_POSE joints set to its values), which is itself a via point at t = 0. Each later SEQ
  starts at the last via point of the one before it. A joint that a SEQ does not name holds the
  value it had at the end of the previous played SEQ (its start pose value for the first one).
* PLAY (optional; a plain Figure 4.1 reader ignores it) lists ITEMs, each with ``seq`` (a SEQ id)
  and ``repeat`` (an integer >= 1, default 1). They are played in order, and repeats are played
  back to back. Without PLAY, each SEQ is played once in document order.
* Via points are numbered from 0, in messages and in ``Motion.with_point``.
* Refused: unknown elements, attributes or stray text; any DTD, ``<!DOCTYPE>`` or entity (no
  external data is ever read); input over ``MAX_FILE_BYTES``; motions that play more than
  ``MAX_PLAYED_POINTS`` via points in all, and at least one; it plays at most ``MAX_DURATION_S``
  seconds, repeats included.
* Errors are ``sim.errors.MotionError`` with one line,
  ``<source>: [DEFINE|START_POSE|PLAY: ][SEQ '<id>': ][JOINT '<name>': ]<problem>[ (line N)]``.
  The line number is given when the error comes from a file element. Failures to read or write a
  file are reported as MotionError too.

Modules (everything public is re-exported here; import from ``sim.motion``):

* ``sim.motion.errors``: the one-line MotionError messages and their helpers;
* ``sim.motion.sequence``: a motion's parts, ``JointValues``, ``JointPose``, ``Sequence``,
  ``PlayItem``;
* ``sim.motion.keyframes``: ``Span``, ``Keyframes`` and the flattening of a played motion;
* ``sim.motion.model``: ``Motion`` and ``validate``; ``sim.motion.edits``: its via-point edits;
* ``sim.motion.validation``: the checks of a motion's parts, which the parser shares;
* ``sim.motion.safe_input``: ``MAX_FILE_BYTES``, bounded reads and the hardened lxml parser;
* ``sim.motion.xml_elements``: the strict reading of XML elements;
* ``sim.motion.xml_io``: ``parse_motion``, ``read_motion``, ``motion_to_bytes``,
  ``write_motion``;
* ``sim.motion.webots_format``: Webots' ``.motion`` text format; ``sim.motion.webots``: its
  import, ``parse_webots_motion``, ``read_webots_motion``; ``sim.motion.webots_export``:
  ``webots_motion_bytes``, ``write_webots_motion``.
"""

from sim.motion.errors import MotionError
from sim.motion.keyframes import Keyframes, Span
from sim.motion.model import Motion, validate
from sim.motion.safe_input import MAX_FILE_BYTES
from sim.motion.sequence import JointPose, JointValues, PlayItem, Sequence
from sim.motion.validation import MAX_DURATION_S, MAX_PLAYED_POINTS, TIME_TYPES
from sim.motion.webots import parse_webots_motion, read_webots_motion
from sim.motion.webots_export import webots_motion_bytes, write_webots_motion
from sim.motion.xml_io import motion_to_bytes, parse_motion, read_motion, write_motion

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_DURATION_S",
    "MAX_PLAYED_POINTS",
    "TIME_TYPES",
    "JointPose",
    "JointValues",
    "Keyframes",
    "Motion",
    "MotionError",
    "PlayItem",
    "Sequence",
    "Span",
    "motion_to_bytes",
    "parse_motion",
    "read_motion",
    "validate",
    "write_motion",
    "parse_webots_motion",
    "read_webots_motion",
    "webots_motion_bytes",
    "write_webots_motion",
]
