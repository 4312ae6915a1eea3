"""Overlay geometry of the browser view from a known balance record, without a browser."""

from __future__ import annotations

import numpy as np
import pytest

from sim.record import Row
from sim.zmp import GroundFrame
from web import overlays as ov

SQUARE = ((0.05, 0.03), (-0.05, 0.03), (-0.05, -0.03), (0.05, -0.03))


def record(flag: bool = False, zmp=(0.01, -0.02)) -> Row:
    return Row.of(zmp=zmp, zmp_simple=zmp, com=(0.012, -0.018, 0.31), cop=(0.011, -0.019),
                  polygon=SQUARE, margin=0.01, flat_polygon=SQUARE, fzmp=zmp,
                  fzmp_margin=0.01, flag=flag, correction=(0.0, 0.0),
                  foot_force=(30.0, 32.0))


def test_support_polygon_is_a_closed_loop_through_every_corner():
    o = ov.overlay_from_record(record())
    assert o.polygon.shape == (5, 3)
    assert np.allclose(o.polygon[0], o.polygon[-1])
    assert np.allclose(o.polygon[:4, :2], SQUARE)
    assert np.allclose(o.polygon[:, 2], ov.LIFT)
    segs = ov.loop_segments(o.polygon)
    assert segs.shape == (4, 2, 3) and np.allclose(segs[-1][1], segs[0][0])
    assert len(o.contacts) == 4


def test_crosshairs_are_centred_on_the_zmp_and_the_com_projection():
    o = ov.overlay_from_record(record())
    for seg in o.zmp_cross:
        assert np.allclose(seg.mean(axis=0)[:2], (0.01, -0.02))
        assert np.isclose(np.linalg.norm(seg[1] - seg[0]), 2 * ov.CROSS_HALF)
    assert np.allclose(o.zmp[:2], (0.01, -0.02))
    assert np.allclose(o.com_cross.mean(axis=(0, 1))[:2], (0.012, -0.018))
    assert np.allclose(o.com_drop[0][0], (0.012, -0.018, 0.31))
    assert np.allclose(o.com_drop[0][1][:2], (0.012, -0.018))
    assert "+0.010" in o.zmp_text and "-0.020" in o.zmp_text
    assert "0.310" in o.com_text
    assert np.allclose(o.cop[:2], (0.011, -0.019))


def test_zmp_is_purple_and_turns_red_while_flagged():
    assert ov.overlay_from_record(record(False)).zmp_color == ov.PURPLE
    flagged = ov.overlay_from_record(record(True))
    assert flagged.zmp_color == ov.RED and flagged.fzmp_color == ov.RED and flagged.flag


@pytest.mark.parametrize("force", [(-0.2, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.2, 0.0), (1.0, 1.0, 0.0)])
def test_wind_arrow_length_is_proportional_to_the_force(force):
    o = ov.overlay_from_record(record(), wind=force, trunk=(0.0, 0.0, 0.3))
    start, end = o.wind
    assert np.allclose(start, (0.0, 0.0, 0.3))
    f = np.array(force)
    assert np.isclose(np.linalg.norm(end - start), ov.WIND_M_PER_N * np.linalg.norm(f))
    assert np.allclose((end - start) / np.linalg.norm(end - start), f / np.linalg.norm(f))


def test_no_wind_no_arrow_and_a_huge_one_is_capped():
    assert ov.overlay_from_record(record()).wind is None
    start, end = ov.wind_arrow((0, 0, 0), (500.0, 0, 0))
    assert np.isclose(np.linalg.norm(end - start), ov.WIND_MAX_M)


def test_overlays_follow_the_tilted_ground():
    frame = GroundFrame.from_slope(0.1)
    o = ov.overlay_from_record(record(), rotation=frame.rotation)
    # back in the ground frame, the loop is the polygon again, LIFT above the plane
    back = frame.to_ground(o.polygon)
    assert np.allclose(back[:4, :2], SQUARE) and np.allclose(back[:, 2], ov.LIFT)
    assert not np.allclose(o.polygon[:, 2], ov.LIFT)  # tilted in the world


def test_missing_cop_and_empty_polygon():
    r = record()
    o = ov.build_overlay(zmp=r.zmp, com=r.com, cop=(float("nan"), float("nan")), fzmp=None,
                         flag=False, polygon=())
    assert o.cop is None and o.fzmp is None and o.polygon.shape == (0, 3)
    assert ov.loop_segments(o.polygon).shape == (0, 2, 3)


def test_convex_hull_drops_inner_points():
    pts = list(SQUARE) + [(0.0, 0.0), (0.01, 0.01)]
    hull = ov.convex_hull_xy(pts)
    assert sorted(hull) == sorted(SQUARE)


def test_a_trace_row_gives_the_overlay_fields():
    cols = {k: [0.0] for k in ("t", "zmp_x", "zmp_y", "com_x", "com_y", "com_z", "cop_x",
                                "fzmp_x", "fzmp_y", "trunk_x", "trunk_y", "trunk_z")}
    cols.update(cop_y=[None], flag=[1], flat_left=[1], flat_right=[0])
    row = ov.trace_row(cols, 0)
    assert row["flag"] is True and row["flat"] == (True, False) and np.isnan(row["cop"][1])


def test_the_three_zmps_get_a_pin_each_standing_out_of_the_foot():
    o = ov.build_overlay(zmp=(0.10, 0.02), com=(0.1, 0.0, 0.3), cop=(0.11, 0.02), fzmp=None, flag=False,
                         polygon=[], zmp_simple=(0.13, 0.025))
    assert o.pins.shape == (3, 2, 3)
    assert [tuple(c[0]) for c in o.pin_colors] == [ov.PURPLE, ov.GREEN, ov.AMBER]
    for pin, xy in zip(o.pins, ((0.10, 0.02), (0.11, 0.02), (0.13, 0.025))):
        assert np.allclose(pin[0], (*xy, ov.LIFT)) and np.allclose(pin[1] - pin[0], (0, 0, ov.PIN_M))
    assert ov.PIN_M > 0.0405 + 0.015  # above HOAP-2's ankle axis, the taller of the two feet
    assert np.allclose(o.zmp_simple, (0.13, 0.025, ov.LIFT))
    flagged = ov.build_overlay(zmp=(0.1, 0.0), com=(0.1, 0.0, 0.3), cop=None, fzmp=(0.1, 0.0), flag=True,
                               polygon=[])
    assert flagged.pins.shape == (1, 2, 3) and tuple(flagged.pin_colors[0, 0]) == ov.RED
    assert flagged.zmp_simple is None


def test_on_a_slope_the_pins_stand_on_the_plane_along_its_normal():
    slope = 0.063
    rot = GroundFrame.from_slope(slope).rotation
    o = ov.build_overlay(zmp=(0.1, 0.0), com=(0.1, 0.0, 0.3), cop=None, fzmp=None, flag=False, polygon=[],
                         rotation=rot)
    direction = (o.pins[0, 1] - o.pins[0, 0]) / ov.PIN_M
    assert np.allclose(direction, rot[:, 2])
