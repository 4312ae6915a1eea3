"""The 3D scene: the robot from the MuJoCo model (mjviser), the ground, the balance overlays.

The robot's geometry comes from mjviser's ``ViserMujocoScene`` (batched handles, one per group of
identical bodies). Its camera tracking moves the whole scene by minus the root body's position,
which our overlays would have to follow; it is turned off here so that everything is drawn in the
world frame (the camera is pointed at the robot instead).

Replay from a trace: the trace CSV holds the joint angles and the waist's world pose, so a frame
is posed exactly. (An older trace without the waist's pose is posed by ``Robot.place``, soles on
the plane and waist upright, then moved rigidly so that the trunk's centre of mass is where the
trace has it.) The contact
points are the sole corners within ``CONTACT_TOL`` of the plane; the support polygon is their
hull (the flat soles' rectangles when none is that close).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import viser

from sim.robot import Robot
from web import overlays as ov

if TYPE_CHECKING:
    from mjviser import ViserMujocoScene

CONTACT_TOL = 0.005
"""Height above the plane [m] below which a sole corner counts as a contact point."""
GHOST_COLOR = (150, 170, 200)
PUSH_COLOR = (220, 40, 40)
PUSH_ARROW_M_PER_N = 0.02
"""A push's arrow: this long per newton [m], ending at the pushed body's centre of mass."""


class RobotScene:
    """The viser scene of one server: robot, ground and overlays.

    Args:
        server: The viser server.
        slope: Ground slope [rad] (downhill along +x).
        robot: Which robot (``sim.robots``; QRIO if None).
        environment_map: Light the scene with viser's environment map (image-based lighting, an
            HDR image) as well as its default lights. Without it a page drawn by software WebGL
            (a browser with no GPU) comes up at once: measured in headless Chromium with
            SwiftShader, the map cost 7-8 CPU-s (4 s on two cores) after each page load, the rest
            of the scene under 1.
    """

    def __init__(self, server: viser.ViserServer, slope: float = 0.0, robot: str | None = None, *,
                 environment_map: bool = True) -> None:
        self.server = server
        if not environment_map:
            server.scene.configure_environment_map(None)
        self.mj: ViserMujocoScene | None = None
        self._load(Robot.load(slope, robot))
        self.updates = 0
        """Scene updates sent (one ``server.atomic()`` block each)."""
        s = server.scene
        self.h_zmp = s.add_line_segments("/overlay/zmp", np.zeros((2, 2, 3)), ov.PURPLE, thickness=0.004)
        self.h_zmp_text = s.add_label("/overlay/zmp/text", "ZMP", font_screen_scale=0.8)
        self.h_com = s.add_line_segments("/overlay/com", np.zeros((2, 2, 3)), ov.BLACK, thickness=0.004)
        self.h_com_drop = s.add_line_segments("/overlay/com_drop", np.zeros((1, 2, 3)), ov.BLACK,
                                              thickness=0.0015)
        self.h_com_text = s.add_label("/overlay/com/text", "CoM", font_screen_scale=0.8)
        self.h_com_ground = s.add_icosphere("/overlay/com_ground", radius=0.006, color=ov.BLACK)
        self.h_cop = s.add_icosphere("/overlay/cop", radius=0.006, color=ov.GREEN)
        self.h_fzmp = s.add_icosphere("/overlay/fzmp", radius=0.009, color=ov.ORANGE)
        self.h_zmp_simple = s.add_icosphere("/overlay/zmp_simple", radius=0.006, color=ov.AMBER, visible=False)
        self.h_pins = s.add_line_segments("/overlay/pins", np.zeros((1, 2, 3)), ov.PURPLE, thickness=0.003,
                                          visible=False)
        self.h_polygon = s.add_line_segments("/overlay/polygon", np.zeros((1, 2, 3)), ov.CYAN,
                                             thickness=0.003)
        self.h_contacts = s.add_point_cloud("/overlay/contacts", np.zeros((1, 3)),
                                            np.array([ov.ORANGE], dtype=np.uint8), point_size=0.006)
        self.h_wind = s.add_arrows("/overlay/wind", np.zeros((1, 2, 3)), ov.YELLOW,
                                   shaft_radius=0.006, head_radius=0.014, head_length=0.03,
                                   visible=False)
        self.h_trail = s.add_line_segments("/overlay/trail", np.zeros((1, 2, 3)), ov.PURPLE,
                                           thickness=0.0015)
        # the ghost: another run's robot as a light stick figure (its links' origins joined to
        # their parents', its soles' outlines), posed in step with the run shown
        self.h_ghost = s.add_line_segments("/ghost", np.zeros((1, 2, 3)), GHOST_COLOR, thickness=0.008,
                                           visible=False)
        self._ghost: np.ndarray | None = None  # segments to send with the next update
        self.h_push = s.add_arrows("/overlay/push", np.zeros((1, 2, 3)), PUSH_COLOR, shaft_radius=0.005,
                                   head_radius=0.012, head_length=0.025, visible=False)
        self._push: np.ndarray | None = None
        self.pose(self._initial())

    def _load(self, robot: Robot) -> None:
        """Show ``robot``: its model's geometry in the scene (replacing the previous robot's)."""
        from mjviser import ViserMujocoScene
        from mjviser.conversions import get_body_name

        if self.mj is not None:
            _remove_geometry(self.mj)
        self.robot = robot
        self.data = mujoco.MjData(robot.model)
        self.ghost_data = mujoco.MjData(robot.model)
        self.mj = ViserMujocoScene(self.server, robot.model, num_envs=1)
        self.mj.camera_tracking_enabled = False
        floor = robot.model.geom("floor")
        self._floor_name = f"/fixed_bodies/{get_body_name(robot.model, floor.bodyid[0])}/floor"
        self._soles = [robot.model.geom(n).id for n in ("left_sole", "right_sole")]

    @property
    def robot_name(self) -> str:
        return self.robot.name

    def set_robot(self, name: str) -> None:
        """Show robot ``name`` (on the current slope) in its initial pose; a no-op if shown."""
        if name == self.robot.name:
            return
        self._load(Robot.load(self.robot.frame.slope, name))
        self.pose(self._initial())
        self.show(None)

    # -- environment ----------------------------------------------------------------------------

    @property
    def rotation(self) -> np.ndarray:
        return self.robot.frame.rotation

    def set_slope(self, slope: float) -> None:
        """Tilt the ground (and the frame overlays are drawn in)."""
        if abs(float(slope) - self.robot.frame.slope) < 1e-12:
            return
        robot = Robot.load(slope, self.robot.name)
        self.robot = robot
        self.data = mujoco.MjData(robot.model)
        self.server.scene.add_grid(self._floor_name, infinite_grid=True, fade_distance=50.0,
                                   shadow_opacity=0.2, plane_opacity=0.4,
                                   wxyz=robot.frame.quat)

    # -- posing ---------------------------------------------------------------------------------

    def _initial(self) -> np.ndarray:
        return self.robot.spec.pose()

    def pose(self, q: ov.Point, trunk: ov.Point | None = None, base: ov.Point | None = None) -> None:
        """Pose the model's data (not yet shown): joints ``q`` (n,), and the waist at ``base``
        (7,: world position and quaternion) when the trace has it, else the trunk CoM at
        ``trunk`` (ground frame) with the waist upright."""
        if base is not None and all(np.isfinite(base)):
            self.data.qpos[:7] = base
            self.data.qpos[self.robot.qpos_index] = np.asarray(q, dtype=float)
            mujoco.mj_kinematics(self.robot.model, self.data)
            return
        self.robot.place(self.data, np.asarray(q, dtype=float))
        if trunk is not None and all(np.isfinite(trunk)):
            target = self.robot.frame.to_world(np.asarray(trunk, dtype=float))
            self.data.qpos[:3] += target - self.data.xipos[self.robot.trunk]
            mujoco.mj_kinematics(self.robot.model, self.data)

    def ghost_segments(self, q: ov.Point, base: ov.Point) -> np.ndarray:
        """(k, 2, 3) the ghost's stick figure for joints ``q`` (n,) and waist ``base`` (7,),
        world frame [m]: each link's origin joined to its parent's, each sole's outline."""
        model, d = self.robot.model, self.ghost_data
        d.qpos[:7] = base
        d.qpos[self.robot.qpos_index] = np.asarray(q, dtype=float)
        mujoco.mj_kinematics(model, d)
        segs = [(d.xpos[int(model.body_parentid[b])], d.xpos[b]) for b in range(2, model.nbody)]
        for g in self._soles:
            size = model.geom_size[g]
            rect = ov.sole_rectangle(d.geom_xpos[g], d.geom_xmat[g], (size[0], size[1]))
            segs += [(rect[k], rect[(k + 1) % 4]) for k in range(4)]
        return np.array(segs, dtype=float)

    def push_arrows(self, pushes: Sequence[tuple[str, Sequence[float]]]) -> np.ndarray | None:
        """(k, 2, 3) an arrow per acting push (body name, world force [N]) on the posed robot:
        from behind the body along the force to its centre of mass; None if there is none."""
        arrows = []
        for body, force in pushes:
            f = np.asarray(force, dtype=float)
            try:
                tip = self.data.xipos[self.robot.model.body(body).id].copy()
            except KeyError:
                continue
            arrows.append((tip - PUSH_ARROW_M_PER_N * f, tip))
        return np.array(arrows, dtype=float) if arrows else None

    def set_pushes(self, pushes: Sequence[tuple[str, Sequence[float]]]) -> None:
        """The pushes acting now (shown with the next ``show``); empty: none."""
        self._push = self.push_arrows(pushes)

    def set_ghost(self, q: ov.Point | None, base: ov.Point | None = None) -> None:
        """Pose the ghost (shown with the next ``show``), or hide it (``q`` None)."""
        if q is None:
            self._ghost = None
        else:
            assert base is not None, "a ghost is posed with its waist (base)"
            self._ghost = self.ghost_segments(q, base)

    def contacts(self, flat: Sequence[bool] = (True, True)) -> tuple[list, list]:
        """(contact points, support polygon) of the posed data, ground frame (x, y)."""
        model, data = self.robot.model, self.data
        corners = []
        for k, g in enumerate(self._soles):
            size = model.geom_size[g]
            rect = ov.sole_rectangle(data.geom_xpos[g], data.geom_xmat[g], (size[0], size[1]))
            rect = rect - data.geom_xmat[g].reshape(3, 3)[:, 2] * size[2]  # the sole's underside
            corners.append((k, self.robot.frame.to_ground(rect)))
        touching = [c[:2] for _, rect in corners for c in rect if c[2] < CONTACT_TOL]
        if touching:
            return touching, ov.convex_hull_xy(touching)
        flat_pts = [c[:2] for k, rect in corners if flat[k] for c in rect]
        return [], ov.convex_hull_xy(flat_pts)

    # -- drawing --------------------------------------------------------------------------------

    def waist(self) -> np.ndarray:
        """Where the robot's waist (its base body) is now, world frame [m]."""
        return self.data.xpos[self.robot.base].copy()

    def draw(self, trail_xy, **overlay) -> None:
        """Send the posed robot, the overlays (``overlays.build_overlay``'s ground-frame inputs)
        and the ZMP trail (k, 2) [m] in one atomic update."""
        rot = self.rotation
        trail = None
        if len(trail_xy) >= 2:
            trail = np.column_stack([trail_xy, np.full(len(trail_xy), ov.LIFT)]) @ rot.T
        self.show(ov.build_overlay(rotation=rot, **overlay), trail)

    def show(self, overlay: ov.Overlay | None, trail: np.ndarray | None = None) -> None:
        """Send the posed robot and ``overlay`` to every client in one atomic update."""
        assert self.mj is not None  # _load (__init__) made it
        with self.server.atomic():
            self.mj.update_from_mjdata(self.data)
            if overlay is not None:
                self._draw(overlay, trail)
            if self._ghost is not None:
                self.h_ghost.points = self._ghost
            self.h_ghost.visible = self._ghost is not None
            if self._push is not None:
                self.h_push.points = self._push
            self.h_push.visible = self._push is not None
        # Without this, viser's sender, which skips windows while an atomic block is open, can
        # keep missing the gaps between our blocks: measured 5 poses/s delivered of 50 made
        # while a job ran; with it, 48 of 48 (python -m web.measure_fps --mode stream).
        self.server.flush()
        self.updates += 1

    def _draw(self, o: ov.Overlay, trail: np.ndarray | None) -> None:
        self.h_zmp.points = o.zmp_cross
        self.h_zmp.colors = np.broadcast_to(np.array(o.zmp_color, np.uint8), (2, 2, 3)).copy()
        self.h_zmp_text.position = o.zmp_cross[0][1] + (0.0, 0.0, 0.01)
        self.h_zmp_text.text = o.zmp_text
        self.h_com.points = o.com_cross
        self.h_com_drop.points = o.com_drop
        self.h_com_text.position = o.com_drop[0][0] + (0.02, 0.0, 0.0)
        self.h_com_text.text = o.com_text
        self.h_com_ground.position = o.com_ground
        if o.cop is not None:
            self.h_cop.position = o.cop
        self.h_cop.visible = o.cop is not None
        if o.fzmp is not None:
            self.h_fzmp.position = o.fzmp
            self.h_fzmp.color = o.fzmp_color
        self.h_fzmp.visible = o.fzmp is not None
        if o.zmp_simple is not None:
            self.h_zmp_simple.position = o.zmp_simple
        self.h_zmp_simple.visible = o.zmp_simple is not None
        if len(o.pins):
            self.h_pins.points = o.pins
            self.h_pins.colors = o.pin_colors
        self.h_pins.visible = len(o.pins) > 0
        segs = ov.loop_segments(o.polygon)
        self.h_polygon.visible = len(segs) > 0
        if len(segs):
            self.h_polygon.points = segs
        self.h_contacts.visible = len(o.contacts) > 0
        if len(o.contacts):
            self.h_contacts.points = o.contacts.astype(np.float32)
            self.h_contacts.colors = np.broadcast_to(np.array(ov.ORANGE, np.uint8),
                                                     (len(o.contacts), 3)).copy()
        self.h_wind.visible = o.wind is not None
        if o.wind is not None:
            self.h_wind.points = o.wind[None]
        if trail is not None and len(trail) >= 2:
            self.h_trail.points = np.stack([trail[:-1], trail[1:]], axis=1)
            self.h_trail.visible = True
        else:
            self.h_trail.visible = False


def _remove_geometry(mj) -> None:
    """Take a ``ViserMujocoScene``'s robot geometry out of the scene. mjviser has no public
    call for it; this is the removal half of its ``rebuild_visual_handles``."""
    with mj._update_lock:
        for group in mj._mesh_groups:
            group.handle.remove()
        mj._mesh_groups.clear()
        for handles in (mj._fixed_geom_handles, mj._fixed_site_handles, mj.site_handles_by_group):
            for handle in handles.values():
                handle.remove()
            handles.clear()
        mj._clear_hull_handles()
