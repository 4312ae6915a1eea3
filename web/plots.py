"""The view's charts as data: uPlot arrays and series options, from traces and results (pure).

Each function returns a :class:`Chart`; ``web.charts_panel`` hands it to viser's ``add_uplot`` /
``GuiUplotHandle``. Nothing here touches viser or the session, so the charts are tested
without a browser.

- :func:`zmp_chart` (Fig. 5.4): ZMP, CoM and the flat soles' polygon extent along x or y over
  time, the fictitious-ZMP steps marked (the FZMP where flagged).
- :func:`joints_chart` (Fig. 5.2): the corrected joints' targets, regular vs corrected.
- :func:`adjustments_chart` (Fig. 5.3): accumulated adjustment of each joint after each iteration.
- :func:`iterations_chart`: FZMP episodes of the regular run and of each iteration.
- :func:`curve_chart`: one joint's interpolated curve through a motion, its via points marked.
- :func:`generations_chart`: the optimiser's cost per generation (best, median, best so far).
- :func:`offsets_chart`: the optimiser's offset of each joint over time (adjustments.csv's
  ``best_{joint}`` columns).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from sim import trace_io
from sim.motion import Motion
from sim.robots import robot_spec
from sim.summary import count_episodes

PLOT_DT = 0.01
"""Sampling period of the time charts [s]: 10 ms keeps a 12 s walk at ~1200 points a series."""
CURVE_DT = 0.01
"""Sampling period of the via-point editor's curve [s]."""
SCALES = {"x": {"time": False}}
"""uPlot scales of every chart: x is seconds or an iteration number, not a date."""
OFF_CHART = 1e9
"""What a missing value (nan) becomes for uPlot, outside the fixed y range so it is not drawn.
uPlot takes nan for a number (its scales turn nan and nothing is drawn: leeoniya/uPlot#996, and
seen here in headless Chromium), and viser sends typed arrays, which cannot hold null."""
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
          "#7f7f7f", "#bcbd22", "#17becf")


@dataclass(frozen=True)
class Chart:
    """uPlot's aligned data (x first, every array the same length) and one series option dict
    per array (the first is the x axis)."""

    title: str
    data: tuple[np.ndarray, ...]
    series: tuple[dict, ...]

    def __post_init__(self) -> None:
        if len(self.data) < 2 or len(self.data) != len(self.series):
            raise ValueError(f"a chart needs x and at least one series, one option each; got "
                             f"{len(self.data)} arrays and {len(self.series)} options")
        n = len(self.data[0])
        if any(len(d) != n for d in self.data):
            raise ValueError("every array of a chart must have the x array's length")

    def uplot(self, pad: float = 0.08) -> tuple[tuple[np.ndarray, ...], dict]:
        """(data, scales) for viser's uPlot: missing values moved to :data:`OFF_CHART` and the
        y range fixed to the finite values' extent plus ``pad`` of it on each side."""
        ys = np.concatenate([np.asarray(d, dtype=float) for d in self.data[1:]])
        ys = ys[np.isfinite(ys)]
        lo, hi = (float(ys.min()), float(ys.max())) if len(ys) else (-1.0, 1.0)
        span = hi - lo if hi > lo else max(abs(hi), 1e-3)
        x = np.asarray(self.data[0], dtype=float)
        keep = np.isfinite(x)
        x = np.where(keep, x, 0.0) if not keep.all() else x
        data = (x, *(np.where(np.isfinite(d), d, OFF_CHART) for d in
                     (np.asarray(d, dtype=float) for d in self.data[1:])))
        x0, x1 = (float(x.min()), float(x.max())) if len(x) else (0.0, 1.0)
        # both ranges fixed: a handle's data can be replaced, and uPlot kept an old x range
        scales = {"x": {"time": False, "auto": False, "range": [x0, x1 if x1 > x0 else x0 + 1.0]},
                  "y": {"auto": False, "range": [lo - pad * span, hi + pad * span]}}
        return data, scales


def _line(label: str, color: str, width: float = 1.5, dash: Sequence[int] | None = None) -> dict:
    s = {"label": label, "stroke": color, "width": width, "points": {"show": False}}
    if dash:
        s["dash"] = list(dash)
    return s


def _marks(label: str, color: str, size: float = 5.0) -> dict:
    """Points only: the line has zero width and gaps stay gaps."""
    return {"label": label, "stroke": color, "width": 0,
            "points": {"show": True, "size": size, "stroke": color, "fill": color}}


def _column(columns: trace_io.Columns, name: str) -> np.ndarray:
    values = columns[name]
    if isinstance(values, np.ndarray):
        return values.astype(float, copy=False)
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _bins(t: np.ndarray, dt: float) -> np.ndarray:
    """Start index of each ``dt`` bin of the step times ``t`` (steps of 1 ms become 10 ms)."""
    if len(t) < 2:
        return np.arange(len(t))
    stride = max(1, int(round(dt / max(float(t[1] - t[0]), 1e-9))))
    return np.arange(0, len(t), stride)


def zmp_chart(columns: trace_io.Columns, axis: str, title: str | None = None,
              dt: float = PLOT_DT) -> Chart:
    """Fig. 5.4 along ``axis`` ("x" or "y") from a trace's columns (``sim.trace_io.read_trace``).

    Series [m]: ZMP, CoM, the flat-sole polygon's lower and upper extent, and the FZMP at the
    steps flagged fictitious (a bin is marked if any of its steps is, so no episode is lost)."""
    if axis not in ("x", "y"):
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
    t = _column(columns, "t")
    start = _bins(t, dt)
    flag = np.asarray(_column(columns, "flag") > 0.5)
    fzmp = _column(columns, f"fzmp_{axis}")
    marked = np.full(len(start), np.nan)
    hits = np.flatnonzero(flag)
    bins, first = np.unique(np.searchsorted(start, hits, side="right") - 1, return_index=True)
    marked[bins] = fzmp[hits[first]]  # each bin's first flagged step
    data = [t[start], _column(columns, f"zmp_{axis}")[start], _column(columns, f"com_{axis}")[start]]
    series = [{"label": "t [s]"}, _line(f"ZMP {axis} [m]", "#8e44ad"), _line(f"CoM {axis} [m]", "#000000", 1.0)]
    if f"flat_{axis}min" in columns:
        data += [_column(columns, f"flat_{axis}min")[start], _column(columns, f"flat_{axis}max")[start]]
        series += [_line("polygon min", "#00bcd4", 1.0, (4, 3)), _line("polygon max", "#00bcd4", 1.0, (4, 3))]
    data.append(marked)
    series.append(_marks("FZMP (fictitious)", "#e74c3c", 4.0))
    if "edge" in columns:  # steps on an edge, marked at the ZMP (each bin with any such step)
        edge = np.asarray(_column(columns, "edge") > 0.5)
        on = np.full(len(start), np.nan)
        hits = np.flatnonzero(edge)
        bins, first = np.unique(np.searchsorted(start, hits, side="right") - 1, return_index=True)
        on[bins] = _column(columns, f"zmp_{axis}")[hits[first]]
        data.append(on)
        series.append(_marks("on an edge", "#f39c12", 3.0))
    return Chart(title or f"ZMP {axis} over time ({count_episodes(flag)} FZMP episodes)", tuple(data), tuple(series))


def three_zmps_chart(columns: trace_io.Columns, axis: str, dt: float = PLOT_DT) -> tuple[Chart, Chart]:
    """The thesis' section 2.2 argument made visible, along ``axis``: the ZMP with every term of
    Eq. 2.13, the centre of pressure of the contact forces and the simplified ZMP of Eqs.
    2.9-2.10 (no link inertia, no external force) as three lines [m], and their gaps to the CoP
    [mm] (a bin's first step, as the other charts sample).

    Returns:
        (the three points over time, the two gaps over time).
    """
    if axis not in ("x", "y"):
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
    t = _column(columns, "t")
    start = _bins(t, dt)
    zmp, cop, simple = (_column(columns, f"{name}_{axis}")[start] for name in ("zmp", "cop", "zmp_simple"))
    full_gap, simple_gap = 1e3 * np.abs(zmp - cop), 1e3 * np.abs(simple - cop)
    with np.errstate(invalid="ignore"):
        worst = (float(np.nanmax(full_gap)) if np.isfinite(full_gap).any() else float("nan"),
                 float(np.nanmax(simple_gap)) if np.isfinite(simple_gap).any() else float("nan"))
    points = Chart(f"three ZMPs, {axis} [m]", (t[start], zmp, cop, simple),
                   ({"label": "t [s]"}, _line("ZMP (all terms)", "#8e44ad"), _line("CoP (contact forces)", "#27ae60", 1.0),
                    _line("simplified ZMP (Eq. 2.9-2.10)", "#e67e22", 1.0, (4, 3))))
    gaps = Chart(f"gap to the CoP, {axis} [mm]: ZMP worst {worst[0]:.3f}, simplified worst {worst[1]:.1f}",
                 (t[start], full_gap, simple_gap),
                 ({"label": "t [s]"}, _line("|ZMP - CoP| [mm]", "#8e44ad"),
                  _line("|simplified ZMP - CoP| [mm]", "#e67e22", 1.0, (4, 3))))
    return points, gaps


def joints_chart(regular: trace_io.Columns, corrected: trace_io.Columns,
                 joints: Sequence[str], dt: float = PLOT_DT) -> Chart:
    """Fig. 5.2: each joint's target [rad], regular run (dashed) vs corrected run, on the regular
    run's time grid (a corrected run that fell ends early: nan after)."""
    if not joints:
        raise ValueError("joints_chart needs at least one joint")
    t = _column(regular, "t")
    pick = _bins(t, dt)
    n_c = len(corrected["t"])
    data = [t[pick]]
    series = [{"label": "t [s]"}]
    for k, name in enumerate(joints):
        color = COLORS[k % len(COLORS)]
        data.append(_column(regular, f"target_{name}")[pick])
        series.append(_line(f"{name} regular", color, 1.0, (5, 4)))
        c = np.full(len(pick), np.nan)
        ok = pick < n_c
        c[ok] = _column(corrected, f"target_{name}")[pick[ok]]
        data.append(c)
        series.append(_line(f"{name} corrected", color, 1.6))
    return Chart("corrected joints: regular vs corrected [rad] (Fig. 5.2)", tuple(data), tuple(series))


def adjustments_chart(columns: trace_io.Columns) -> Chart:
    """Fig. 5.3 from ``adjustments.csv`` (``app.result_files``): one series per iteration and
    joint; a colour per joint, the last iteration solid, the earlier ones dashed."""
    names = [c for c in columns if c != "t"]
    if not names:
        raise ValueError("no iteration adjusted the motion (adjustments.csv has only t)")
    iterations = sorted({c.split("_", 1)[0] for c in names}, key=lambda s: int(s[2:]))
    joints = list(dict.fromkeys(c.split("_", 1)[1] for c in names))
    data = [_column(columns, "t")]
    series = [{"label": "t [s]"}]
    for name in names:
        it, joint = name.split("_", 1)
        last = it == iterations[-1]
        data.append(_column(columns, name))
        series.append(_line(f"{it} {joint}", COLORS[joints.index(joint) % len(COLORS)],
                            1.6 if last else 1.0, None if last else (4, 3)))
    return Chart("accumulated adjustments per iteration [rad] (Fig. 5.3)", tuple(data), tuple(series))


def iterations_chart(result: Mapping) -> Chart:
    """FZMP episodes per iteration from a job's ``result.json`` (iteration 0 = the regular run;
    an iteration whose run fell is marked separately)."""
    iters = list(result.get("iterations") or [])
    x = np.arange(len(iters) + 1, dtype=float)
    episodes = np.array([result["regular"]["fzmp_episodes"]] + [it["fzmp_episodes"] for it in iters],
                        dtype=float)
    fell = np.array([np.nan] + [it["fzmp_episodes"] if it.get("fell") else np.nan for it in iters],
                    dtype=float)
    return Chart(f"FZMP episodes per iteration (actual: {result['actual']['fzmp_episodes']})",
                 (x, episodes, fell),
                 ({"label": "iteration"}, {**_line("FZMP episodes", "#8e44ad", 2.0),
                                           "points": {"show": True, "size": 7}},
                  _marks("run fell", "#e74c3c", 9.0)))


def curve_chart(motion: Motion, seq: str, joint: str, index: int | None = None,
                interp: str = "simple", dt: float = CURVE_DT) -> Chart:
    """The joint's commanded curve through the whole motion [rad] with SEQ ``seq``'s via points
    marked (every time that SEQ is played; a ``*``, not commanded, is not marked), and via point
    ``index`` highlighted."""
    robot = robot_spec(motion.robot)
    if joint not in robot.index:
        raise ValueError(f"unknown joint {joint!r} for robot {robot.name}")
    keys = motion.keyframes(robot.pose())
    traj = keys.trajectory(interp)
    k = robot.index[joint]
    grid = np.arange(0.0, float(keys.times[-1]) + dt / 2, dt)
    chosen: list[float] = []
    row = 1  # keyframe 0 is the initial pose
    points: list[int] = []
    for span in keys.spans:
        n = motion.sequence(span.seq).n_points
        if span.seq == seq:
            points.extend(range(row, row + n))
            if index is not None and 0 <= index < n:
                chosen.append(float(keys.times[row + index]))
        row += n
    rows = np.array(points, dtype=int)
    marks_t = keys.times[rows] if len(rows) else np.zeros(0)
    x = np.union1d(grid, marks_t)
    curve = traj.sample(x)[:, k]
    vias = np.full(len(x), np.nan)
    sel = np.full(len(x), np.nan)
    if len(rows):
        assert keys.commanded is not None  # Keyframes.__post_init__ sets it
        at = np.searchsorted(x, marks_t)
        vias[at] = np.where(keys.commanded[rows, k], keys.q[rows, k], np.nan)  # a '*' is no mark
        for tc in chosen:
            j = int(np.searchsorted(x, tc))
            sel[j] = curve[j]
    return Chart(f"{joint}: commanded curve ({interp}), {seq}'s via points",
                 (x, curve, vias, sel),
                 ({"label": "t [s]"}, _line(f"{joint} [rad]", "#1f77b4", 1.5),
                  _marks(f"{seq} via points", "#ff7f0e", 6.0), _marks("selected", "#e74c3c", 10.0)))


COST_FLOOR = 1e-12
"""A cost is drawn as log10(max(cost, COST_FLOOR)): a clean run's cost is its tie term alone
(~1e-9), a fall's above 3 x the run's steps (``sim.correct.cost``)."""


def generations_chart(generations: Sequence[Mapping], regular_cost: float | None = None) -> Chart:
    """The optimiser's cost per generation, log10 (``Generation.to_dict()`` records, as in
    generations.jsonl or result.json): the generation's best and median, the best so far, and the
    regular run's cost as a flat line if given."""
    if not generations:
        raise ValueError("no generation yet")
    x = np.array([g["generation"] for g in generations], dtype=float)
    log = lambda key: np.log10(np.maximum([float(g[key]) for g in generations], COST_FLOOR))  # noqa: E731
    data = [x, log("best_cost"), log("median_cost"), log("best_so_far")]
    series = [{"label": "generation"}, {**_line("best (log10 cost)", "#1f77b4", 2.0), "points": {"show": True, "size": 5}},
              _line("median", "#7f7f7f", 1.0), _line("best so far", "#000000", 1.0, (4, 3))]
    if regular_cost is not None:
        data.append(np.full(len(x), np.log10(max(float(regular_cost), COST_FLOOR))))
        series.append(_line("regular run", "#e74c3c", 1.0, (2, 2)))
    last = generations[-1]
    return Chart(f"cost per generation ({last['runs']} runs; generation {int(x[-1])}'s best: "
                 f"{last['fzmp_episodes']} FZMP episodes, fell {last['fell']})", tuple(data), tuple(series))


def offsets_chart(columns: trace_io.Columns) -> Chart:
    """The optimiser's offsets [rad] over time from adjustments.csv (``best_{joint}`` columns)."""
    names = [c for c in columns if c.startswith("best_")]
    if not names:
        raise ValueError("adjustments.csv has no best_ columns (not an optimiser's result)")
    data = [_column(columns, "t")] + [_column(columns, n) for n in names]
    series = [{"label": "t [s]"}] + [_line(n[5:], COLORS[k % len(COLORS)], 1.4) for k, n in enumerate(names)]
    return Chart("offset curves the search kept [rad]", tuple(data), tuple(series))
