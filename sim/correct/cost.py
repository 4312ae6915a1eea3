"""The optimiser's cost: one number per candidate run that orders runs as the judge does.

The judge is ``sim.counterbalance.better`` (no fall; the tilt limit; fewer imbalance events,
i.e. FZMP episodes + edge events; less time on an edge; fewer flagged steps). The cost is built
so that whenever ``better(a, b)`` holds, ``cost(a) < cost(b)``: tiers, each worth more than
everything below it can add, and the counts inside a tier weighted lexicographically
(M = the full run's steps + 1, so a count of steps, of events or of edge steps is < M):

    no fall:   E + (G + (F + tie) / M) / M            (+ M when over the tilt limit)
    fell:      3 M + (M - steps) + FALL_EVENT E + (over + (G + (F + tie) / M) / M) / 2

with E the events, G the edge steps, F the flagged steps, ``over`` 1 when the largest loaded-sole
tilt passes the limit. Two falls: an earlier fall or more events costs more, whatever the rest
(a Pareto order, which is what the judge asks of two falls; one step later is worth 1, one event
``FALL_EVENT``), and the rest orders them as it does runs that do not fall.

``tie`` in [0, 1) carries the continuous terms, where the counts give no direction: how far and
how long the FZMP left the polygon (m s), the distance lost against the regular run, and the size
of the offsets (the applied ones, and the part that the clip cut off, so the search does not
drift into the clipped region). It decides among candidates whose counts are equal (chiefly the
clean ones, 0 events: then the smallest correction wins), and never reorders candidates the
counts separate. CMA-ES uses only the ranks of the costs of a generation, so the tiers' sizes
cost it nothing. (Float64 keeps every count apart: at 14 M ~ 2e5 its spacing is 3e-11, the
flagged steps' weight in a fall 1 / (2 M^2) ~ 3e-9.)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sim.runner import RunResult, Summary

FALL_EVENT = 10
"""Among falls, one event more costs as much as falling this many steps earlier."""
OFFSET_SCALE = 0.02
"""[rad] an RMS offset of this size makes the offset term 1 (before the squash to [0, 1))."""
EXCURSION_SCALE = 1e-3
"""[m s] the FZMP's summed distance outside the polygon that makes that term 1."""
DISTANCE_SCALE = 0.05
"""[1] a share of the regular run's distance lost that makes that term 1."""


@dataclass(frozen=True)
class Score:
    """What the cost needs of one run: its summary and the FZMP's excursion
    (sum over flagged steps of the distance outside the flat-sole polygon times dt [m s])."""

    summary: Summary
    excursion: float

    def to_dict(self) -> dict:
        return {"summary": self.summary.to_dict(), "excursion": self.excursion}

    @classmethod
    def from_dict(cls, d: dict) -> Score:
        return cls(Summary(**d["summary"]), float(d["excursion"]))


def score_of(result: RunResult, dt: float) -> Score:
    """The :class:`Score` of a run (``dt`` its step [s])."""
    m = np.asarray(result.trace.fzmp_margin, dtype=float)
    out = float(np.sum(np.clip(-m[np.isfinite(m)], 0.0, None) * np.asarray(result.trace.flag)[np.isfinite(m)])) * dt
    return Score(result.summary, round(out, 12))


def events(s: Summary) -> int:
    """The judge's imbalance events: FZMP episodes plus edge events."""
    return int(s.fzmp_episodes + s.edge_events)


def clean(s: Summary) -> bool:
    """No fall, no FZMP episode, nothing on an edge."""
    return not s.fell and events(s) == 0 and s.edge_time_s == 0.0 and s.fzmp_steps == 0


@dataclass(frozen=True)
class CostModel:
    """The cost of runs of one problem.

    Attributes:
        steps: The full run's steps (a run that does not fall records this many).
        dt: The step [s].
        tilt_limit: The judge's tilt limit [deg] (the regular run's largest tilt + slack; inf
            when the regular run fell).
        distance: The regular run's distance [m] (the reference of the distance term).
        rank: "judge": E counts the judge's imbalance events (the ordering of the module
            docstring); "targets": E counts only the FZMP episodes, so that less time on an edge
            is a gain even when it comes as more, shorter edge events
            (``CorrectionConfig.rank``).
    """

    steps: int
    dt: float
    tilt_limit: float
    distance: float
    rank: str = "judge"

    def tie(self, score: Score, applied_rms: float = 0.0, clipped_rms: float = 0.0) -> float:
        """The continuous terms, squashed to [0, 1)."""
        s = score.summary
        lost = max(0.0, (self.distance - s.distance_m) / max(abs(self.distance), 1e-3))
        raw = (score.excursion / EXCURSION_SCALE + lost / DISTANCE_SCALE
               + (applied_rms + clipped_rms) / OFFSET_SCALE)
        return raw / (1.0 + raw) if math.isfinite(raw) else 1.0 - 1e-12

    def __call__(self, score: Score, applied_rms: float = 0.0, clipped_rms: float = 0.0) -> float:
        """The cost of a run (``applied_rms``, ``clipped_rms``: its offsets' sizes [rad])."""
        return self.value(score.summary, self.tie(score, applied_rms, clipped_rms))

    @property
    def over(self) -> float:
        """Where the tier over the tilt limit starts."""
        return float(self.steps + 1)

    @property
    def fall(self) -> float:
        """Where the tier of falls starts."""
        return 3.0 * (self.steps + 1)

    def value(self, s: Summary, tie: float) -> float:
        """The cost of summary ``s`` with tie term ``tie`` in [0, 1) (module docstring)."""
        m = self.steps + 1
        e = min(events(s) if self.rank == "judge" else int(s.fzmp_episodes), self.steps)
        edge = min(int(round(s.edge_time_s / self.dt)), self.steps)
        flagged = min(int(s.fzmp_steps), self.steps)
        over = s.max_sole_tilt_deg > self.tilt_limit
        rest = (edge + (flagged + tie) / m) / m
        if s.fell:
            return self.fall + (m - min(s.steps, self.steps)) + FALL_EVENT * e + (over + rest) / 2
        return (self.over if over else 0.0) + e + rest

    def tier(self, cost: float) -> str:
        """The cost's tier: "fell", "over tilt", or "kept" (no fall, within the tilt limit)."""
        return "fell" if cost >= self.fall else ("over tilt" if cost >= self.over else "kept")

    def counts(self, s: Summary) -> float:
        """The cost without its tie terms: what the counts alone make of ``s`` (equal counts,
        equal value; the optimiser's stall test)."""
        return self.value(s, 0.0)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["tilt_limit"] = None if math.isinf(self.tilt_limit) else self.tilt_limit
        return d


