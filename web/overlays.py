"""Overlay geometry from a balance record or a trace row: pure functions, no viser, no browser.

Everything a record gives is in the ground frame (``sim.record.Row``); the geometry
here is returned in the world frame (the ground frame rotated by ``rotation``, the columns of
which are the plane's axes, as ``sim.zmp.GroundFrame.rotation``), lifted ``LIFT`` above the
plane so that it is drawn over the floor. Colours are 0..255 RGB tuples.

* ZMP crosshair: purple, red while the step is flagged fictitious; CoM crosshair: black, centred
  on the CoM's ground projection, with a vertical line from the CoM down to it.
* The three ZMPs of thesis section 2.2 side by side: the full ZMP (purple), the CoP of the
  contact forces (green) and the simplified ZMP of Eqs. 2.9-2.10 (amber), each a marker on the
  ground and a pin ``PIN_M`` tall above it: a sole covers its ground point, the pin stands out
  of the foot, so the three can be told apart at the default zoom.
* Support polygon: a closed cyan loop (first point repeated at the end).
* Wind arrow: yellow, from the trunk, along the force, ``WIND_M_PER_N`` metres per newton.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, TypeAlias, TypeGuard

import numpy as np

from sim import trace_io

PURPLE = (160, 32, 240)
RED = (230, 0, 0)
BLACK = (0, 0, 0)
CYAN = (0, 200, 230)
YELLOW = (255, 210, 0)
ORANGE = (255, 140, 0)
GREEN = (0, 170, 60)
AMBER = (230, 126, 34)

LIFT = 0.002
"""Height of ground overlays above the plane [m]."""
CROSS_HALF = 0.04
"""Half the length of a crosshair's arms [m]: beyond a 0.10 x 0.06 m sole, so it shows past it."""
PIN_M = 0.07
"""Height of the pins above the ZMP, the CoP and the simplified ZMP [m] (above an ankle)."""
WIND_M_PER_N = 0.25
"""Length of the wind arrow per newton of force [m/N]."""
WIND_M_PER_MS = 0.025
"""Length of the wind arrow per m/s of air speed in aero mode [m s/m] (10 m/s, which pushes the
standing robot with about 4 N, is drawn 0.25 m long)."""
WIND_MAX_M = 0.4
"""Longest wind arrow drawn [m] (a larger force is drawn at this length)."""


Point: TypeAlias = Sequence[float] | np.ndarray
"""A point or vector given as numbers: a sequence or an array."""


def _world(points_g: np.ndarray, rotation: np.ndarray | None) -> np.ndarray:
    p = np.asarray(points_g, dtype=float)
    return p if rotation is None else p @ np.asarray(rotation, dtype=float).T


def _ground3(xy: Point, z: float = LIFT) -> np.ndarray:
    return np.array([float(xy[0]), float(xy[1]), z])


def finite_xy(xy: Point | None) -> TypeGuard[Point]:
    return xy is not None and len(xy) >= 2 and all(
        v is not None and math.isfinite(float(v)) for v in xy[:2])


def crosshair(center_xy: Point, *, half: float = CROSS_HALF,
              rotation: np.ndarray | None = None) -> np.ndarray:
    """(2, 2, 3) two segments (along x and along y of the ground) crossing at ``center_xy``."""
    c = _ground3(center_xy)
    seg = np.array([[c - (half, 0, 0), c + (half, 0, 0)], [c - (0, half, 0), c + (0, half, 0)]])
    return _world(seg, rotation)


def closed_loop(polygon: Sequence[Sequence[float]], *,
                rotation: np.ndarray | None = None) -> np.ndarray:
    """(n + 1, 3) the polygon's corners with the first repeated at the end ((0, 3) if empty)."""
    pts = [_ground3(p) for p in polygon if finite_xy(p)]
    if not pts:
        return np.zeros((0, 3))
    pts.append(pts[0])
    return _world(np.array(pts), rotation)


def loop_segments(loop: np.ndarray) -> np.ndarray:
    """(n, 2, 3) the segments of a closed loop (``closed_loop``'s output)."""
    loop = np.asarray(loop, dtype=float)
    if len(loop) < 2:
        return np.zeros((0, 2, 3))
    return np.stack([loop[:-1], loop[1:]], axis=1)


def wind_arrow(origin: Point, force: Point, *,
               m_per_n: float = WIND_M_PER_N, max_len: float = WIND_MAX_M) -> np.ndarray | None:
    """(2, 3) start and end of the wind arrow (world frame), or None when there is no wind.

    The length is ``m_per_n`` times the force's magnitude, capped at ``max_len``.
    """
    f = np.asarray(force, dtype=float)
    mag = float(np.linalg.norm(f))
    if mag < 1e-9 or not math.isfinite(mag):
        return None
    length = min(m_per_n * mag, max_len)
    start = np.asarray(origin, dtype=float)
    return np.array([start, start + f / mag * length])


def zmp_color(flag: bool) -> tuple[int, int, int]:
    """Red while the step is flagged fictitious, purple otherwise."""
    return RED if flag else PURPLE


def sole_rectangle(center: np.ndarray, xmat: np.ndarray, half: tuple[float, float]) -> np.ndarray:
    """(4, 3) corners of a sole (box half-sizes ``half`` along its x, y), counter-clockwise."""
    hx, hy = half
    axes = np.asarray(xmat, dtype=float).reshape(3, 3)
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return np.asarray(center, dtype=float) + local[:, :1] * axes[:, 0] + local[:, 1:] * axes[:, 1]


def convex_hull_xy(points: Sequence[Sequence[float]]) -> list[tuple[float, float]]:
    """Convex hull (monotone chain) of 2-D points, counter-clockwise, no repeated point."""
    pts = sorted({(round(float(p[0]), 9), round(float(p[1]), 9)) for p in points})
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


@dataclass(frozen=True)
class Overlay:
    """Geometry of one frame's overlays, world frame [m]."""

    zmp_cross: np.ndarray              # (2, 2, 3)
    zmp_color: tuple[int, int, int]
    zmp_text: str
    com_cross: np.ndarray              # (2, 2, 3), at the CoM's ground projection
    com_drop: np.ndarray               # (1, 2, 3): CoM down to its ground projection
    com_text: str
    com_ground: np.ndarray             # (3,)
    cop: np.ndarray | None             # (3,) or None without contact
    polygon: np.ndarray                # (n + 1, 3) closed loop
    contacts: np.ndarray               # (m, 3)
    fzmp: np.ndarray | None            # (3,)
    fzmp_color: tuple[int, int, int]
    flag: bool
    wind: np.ndarray | None            # (2, 3) arrow or None
    zmp_simple: np.ndarray | None = None  # (3,) the simplified ZMP, or None
    pins: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))  # (k, 2, 3): ZMP, CoP,
    # simplified ZMP (those known)
    pin_colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3), np.uint8))  # RGB

    @property
    def zmp(self) -> np.ndarray:
        return self.zmp_cross[0].mean(axis=0)


def build_overlay(*, zmp: Sequence[float], com: Sequence[float], cop: Sequence[float] | None,
                  fzmp: Sequence[float] | None, flag: bool,
                  polygon: Sequence[Sequence[float]],
                  contacts: Sequence[Sequence[float]] = (),
                  wind: Sequence[float] = (0.0, 0.0, 0.0),
                  wind_mode: str = "force",
                  trunk: Sequence[float] | None = None,
                  zmp_simple: Sequence[float] | None = None,
                  rotation: np.ndarray | None = None) -> Overlay:
    """The overlays of one step; inputs in the ground frame, ``wind`` in the world frame ([N] in
    "force" mode, [m/s] in "aero" mode, drawn at ``WIND_M_PER_N`` or ``WIND_M_PER_MS``),
    ``trunk`` (ground frame) where the wind arrow starts (the CoM if None), ``zmp_simple`` the
    simplified ZMP (none drawn if None)."""
    flag = bool(flag)
    com3 = np.array([float(c) for c in com[:3]])
    com_g = _ground3(com3[:2])
    cross_zmp = crosshair(zmp, rotation=rotation)
    cross_com = crosshair(com3[:2], rotation=rotation)
    drop = _world(np.array([[com3, com_g]]), rotation)
    contact_pts = [np.array([float(c[0]), float(c[1]), LIFT]) for c in contacts if finite_xy(c)]
    origin = _world(np.asarray(trunk if trunk is not None else com3, dtype=float)[:3], rotation)
    pins, colors = [], []
    for xy, color in ((zmp, zmp_color(flag)), (cop, GREEN), (zmp_simple, AMBER)):
        if finite_xy(xy):
            base = _ground3(xy)
            pins.append(_world(np.array([base, base + (0.0, 0.0, PIN_M)]), rotation))
            colors.append((color, color))
    return Overlay(
        zmp_cross=cross_zmp, zmp_color=zmp_color(flag),
        zmp_text=f"ZMP ({float(zmp[0]):+.3f}, {float(zmp[1]):+.3f}) m",
        com_cross=cross_com, com_drop=drop,
        com_text=f"CoM ({com3[0]:+.3f}, {com3[1]:+.3f}, {com3[2]:.3f}) m",
        com_ground=_world(com_g, rotation),
        cop=_world(_ground3(cop), rotation) if finite_xy(cop) else None,
        polygon=closed_loop(polygon, rotation=rotation),
        contacts=_world(np.array(contact_pts), rotation) if contact_pts else np.zeros((0, 3)),
        fzmp=_world(_ground3(fzmp), rotation) if finite_xy(fzmp) else None,
        fzmp_color=RED if flag else ORANGE, flag=flag,
        wind=wind_arrow(origin, wind, m_per_n=WIND_M_PER_N if wind_mode == "force" else WIND_M_PER_MS),
        zmp_simple=_world(_ground3(zmp_simple), rotation) if finite_xy(zmp_simple) else None,
        pins=np.array(pins).reshape(-1, 2, 3), pin_colors=np.array(colors, np.uint8).reshape(-1, 2, 3),
    )


def overlay_from_record(record, *, wind: Sequence[float] = (0.0, 0.0, 0.0),
                        trunk: Sequence[float] | None = None,
                        rotation: np.ndarray | None = None) -> Overlay:
    """Overlays of a step's ``sim.record.Row``: the support polygon is ``record.polygon``
    (the hull of the contact points), whose corners are also drawn as the contact points."""
    return build_overlay(zmp=record.zmp, com=record.com, cop=record.cop, fzmp=record.fzmp,
                         flag=record.flag, polygon=record.polygon, contacts=record.polygon,
                         wind=wind, trunk=trunk, zmp_simple=record.zmp_simple, rotation=rotation)


def trace_row(columns: trace_io.Columns, i: int) -> dict[str, Any]:
    """Step ``i`` of a trace read by ``sim.trace_io.read_trace`` as column values
    (``sim.trace_io.values_at``: "zmp" (x, y), "flag", "flat" (left, right), "trunk", ...);
    ``zmp_simple`` None in a trace written before it was recorded."""
    return {"zmp_simple": None, **trace_io.values_at(columns, i)}
