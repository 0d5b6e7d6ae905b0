"""Tidy frame -> cells: one (environment, algorithm, configuration group) with its seeds aligned.

Seeds of one group share the evaluation schedule (it is part of the group hash). Where one seed is
shorter (still running, stopped early) every seed is cut to the shortest common schedule, as the
paper's plotting script did, and a note says so. Runs whose evaluation frames differ, not only in
length, cannot be averaged point by point: that is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

import numpy as np
import pandas as pd

from igx.errors import IgxError
from igx.report import grid
from igx.report.stats import auc_per_run, final_per_run, final_window


class ScheduleMismatch(IgxError):
    """Runs of one group were evaluated at different frames."""


@dataclass(frozen=True, eq=False)  # compared and hashed by identity: it holds arrays
class Cell:
    env: str
    algo: str
    group: str
    run_ids: tuple[str, ...]
    seeds: tuple[int, ...]
    statuses: tuple[str, ...]
    frames: np.ndarray  # (points,) the common evaluation schedule
    returns: np.ndarray  # (seeds, points) mean evaluation return
    success: np.ndarray  # (seeds, points) success rate
    created_at: datetime  # the newest run's: breaks ties between groups
    notes: tuple[str, ...] = ()
    return_std: np.ndarray | None = None  # (seeds, points) std of each evaluation's episode returns
    episodes: np.ndarray | None = None  # (seeds, points) episodes behind each evaluation point
    frames_total: int = 0  # the runs' frame budget (the largest of the group's, should they differ)
    config: dict = field(default_factory=dict)  # the group's configuration, without the seed
    departures: tuple[str, ...] = ()  # "key=value" where the configuration is not igx's default

    @property
    def label(self) -> str:
        return f"{self.env} x {self.algo} [group {self.group}]"

    @property
    def n_seeds(self) -> int:
        return len(self.seeds)

    @property
    def last_frame(self) -> int:
        return int(self.frames[-1])

    @property
    def scores(self) -> np.ndarray:
        """What the environment is scored by: success rate on ViZDoom, return elsewhere."""
        return self.success if grid.uses_success_rate(self.env) else self.returns

    @property
    def schedule(self) -> tuple[int, ...]:
        return tuple(int(f) for f in self.frames)

    def episode_counts(self) -> tuple[int, ...]:
        """The distinct episode counts of the cell's evaluation points."""
        return () if self.episodes is None else tuple(sorted({int(e) for e in self.episodes.ravel()}))

    def point_noise_var(self, success: bool) -> np.ndarray | None:
        """(seeds, points): each evaluation's sampling variance of its mean from its episodes:
        return_std^2 / episodes, or for a success rate p(1-p)/episodes with p = (k + 1) / (E + 2)
        (a rate seen at 0 or 1 still has the noise of E episodes)."""
        if self.episodes is None:
            return None
        episodes = np.maximum(self.episodes, 1.0)
        if success:
            rate = (self.success * episodes + 1.0) / (episodes + 2.0)
            return rate * (1.0 - rate) / episodes
        return np.square(self.return_std) / episodes

    def noise_var(self, metric: str) -> np.ndarray | None:
        """Each run's sampling variance of its `metric` score from its evaluation episodes: the
        score averages w points, each a mean over `episodes` episodes, so var = mean(var_p) / w."""
        point_var = self.point_noise_var(metric == "final_success")
        if point_var is None:
            return None
        window = final_window(point_var.shape[1]) if metric.startswith("final") else point_var.shape[1]
        return point_var[:, -window:].mean(axis=1) / window

    def final_returns(self) -> np.ndarray:
        return final_per_run(self.returns)

    def auc_returns(self) -> np.ndarray:
        return auc_per_run(self.returns)

    def final_success(self) -> np.ndarray:
        return final_per_run(self.success)

    def normalised_finals(self) -> np.ndarray | None:
        """Per-run final scores on a common scale: success rate, or return / V*_L; None if neither."""
        kind = grid.normalised_score_kind(self.env)
        if kind is None:
            return None
        if kind == "success":
            return self.final_success()
        return self.final_returns() / grid.agent_optimal_value(self.env)


def build_cells(frame: pd.DataFrame, configs: dict[str, dict] | None = None) -> list[Cell]:
    """Every (env, algo, group) of the frame as an aligned cell, in the paper's order; `configs`
    (group -> configuration) gives each cell its group's configuration."""
    if frame.empty:
        return []
    ordered = frame.sort_values(["env", "algo", "group", "seed", "run_id", "frames"], kind="stable")
    # one pass of numpy slicing per group: pandas groupby per run costs more than the statistics
    keys = ordered[["env", "algo", "group"]].to_numpy()
    starts = np.flatnonzero(np.r_[True, (keys[1:] != keys[:-1]).any(axis=1)])
    bounds = zip(starts, np.r_[starts[1:], len(ordered)])
    cells = [align_group(ordered.iloc[begin:end], configs or {}) for begin, end in bounds]
    return sorted(cells, key=lambda c: (grid.env_order(c.env), grid.algorithm_order(c.algo), c.group))


def align_group(rows: pd.DataFrame, configs: dict[str, dict]) -> Cell:
    """One group's runs (rows sorted by seed, run, frames) cut to their shortest common schedule;
    ScheduleMismatch if their evaluation frames differ."""
    run_ids = rows["run_id"].to_numpy()
    starts = np.flatnonzero(np.r_[True, run_ids[1:] != run_ids[:-1]])
    ends = np.r_[starts[1:], len(rows)]
    frames = rows["frames"].to_numpy()
    schedules = {run_ids[b]: frames[b:e] for b, e in zip(starts, ends)}
    shortest_id = min(schedules, key=lambda run_id: (len(schedules[run_id]), run_id))
    common = schedules[shortest_id]
    first = rows.iloc[0]
    for run_id, schedule in schedules.items():
        if not np.array_equal(schedule[: len(common)], common):
            raise ScheduleMismatch(
                f"runs {shortest_id} and {run_id} of {first['env']} x {first['algo']} (group "
                f"{first['group']}) were evaluated at different frames ({_show(common)} vs "
                f"{_show(schedule)}); igx does not average them: compare them apart with --group "
                "or drop one with `igx rm`")
    points = len(common)
    returns, success = rows["return_mean"].to_numpy(), rows["success_rate"].to_numpy()
    spread, episodes = rows["return_std"].to_numpy(), rows["episodes"].to_numpy()
    heads = rows.iloc[starts]
    notes = ()
    longest = max(len(s) for s in schedules.values())
    if longest > points:
        notes = (f"{first['env']} x {first['algo']} [group {first['group']}]: every seed cut to the "
                 f"shortest common schedule ({points} of {longest} evaluation points, up to "
                 f"{int(common[-1])} frames), as the paper did; run {shortest_id} is shorter",)
    return Cell(env=first["env"], algo=first["algo"], group=first["group"],
                run_ids=tuple(heads["run_id"]), seeds=tuple(int(seed) for seed in heads["seed"]),
                statuses=tuple(heads["status"]), frames=common.astype(np.int64),
                returns=np.stack([returns[b:b + points] for b in starts]).astype(float),
                success=np.stack([success[b:b + points] for b in starts]).astype(float),
                created_at=heads["created_at"].max(), notes=notes,
                return_std=np.stack([spread[b:b + points] for b in starts]).astype(float),
                episodes=np.stack([episodes[b:b + points] for b in starts]).astype(float),
                frames_total=int(heads["frames_total"].max()), config=dict(configs.get(first["group"], {})))


def _show(schedule: np.ndarray, shown: int = 3) -> str:
    head = ", ".join(str(int(f)) for f in schedule[:shown])
    return f"{head}, ..." if len(schedule) > shown else head


def primary_cells(cells: list[Cell], named_groups: bool = False) -> tuple[dict[tuple[str, str], Cell], list[str]]:
    """One cell per (env, algo) for aggregates and claims, with a note where there was a choice:
    igx's default configuration first (unless the user named the groups), then the group run at
    the paper's frame budget, then the most seeds, the most frames, the newest."""
    by_pair: dict[tuple[str, str], list[Cell]] = {}
    for cell in cells:
        by_pair.setdefault((cell.env, cell.algo), []).append(cell)
    chosen, notes = {}, []
    for pair, options in by_pair.items():
        best = max(options, key=lambda c: preference(c, named_groups))
        chosen[pair] = best
        if len(options) > 1:
            others = ", ".join(c.group for c in options if c is not best)
            why = ", ".join(reason for reason in choice_reasons(best, named_groups)) or "the most seeds and frames"
            notes.append(f"{pair[0]} x {pair[1]} has {len(options)} configuration groups; aggregates "
                         f"and claims use group {best.group} ({best.n_seeds} seeds, {best.last_frame} "
                         f"frames: {why}), not {others}; pick one with --group")
    return chosen, notes


def at_paper_budget(cell: Cell) -> bool:
    protocol = grid.paper_protocol(cell.env)
    return protocol is not None and cell.frames_total == protocol[0]


def preference(cell: Cell, named_groups: bool) -> tuple:
    default = named_groups or not cell.departures
    return (default, at_paper_budget(cell), cell.n_seeds, cell.last_frame, cell.created_at)


def choice_reasons(cell: Cell, named_groups: bool) -> list[str]:
    reasons = []
    if not cell.departures and not named_groups:
        reasons.append("default configuration")
    if at_paper_budget(cell):
        reasons.append("the paper's frame budget")
    return reasons


def protocol_notes(cells: list[Cell]) -> list[str]:
    """Where runs are shorter or fewer than the paper's (2^20 frames, 10 seeds on Minigrid; 2^21
    and 3 on ViZDoom; 2^17 and 3 taken for the Section 4 examples, for which the paper gives none):
    one line per kind of shortfall, cells grouped by how far they got."""
    shorter, fewer = [], []
    pairs = [(cell.env, cell.algo) for cell in cells]
    for cell in cells:
        protocol = grid.paper_protocol(cell.env)
        if protocol is None:
            continue
        frames, seeds = protocol
        label = cell.label if pairs.count((cell.env, cell.algo)) > 1 else f"{cell.env} x {cell.algo}"
        if cell.last_frame < frames:
            shorter.append((label, cell.last_frame))
        if cell.n_seeds < seeds:
            fewer.append((label, cell.n_seeds))
    notes = []
    if shorter:
        notes.append("shorter than the paper's runs (2^20 frames on Minigrid, 2^21 on ViZDoom, 2^17 taken "
                     "for the Section 4 examples): "
                     + _grouped(shorter, len(cells), "frames"))
    if fewer:
        notes.append("fewer seeds than the paper's (10 on Minigrid, 3 on ViZDoom and the Section 4 examples): "
                     + _grouped(fewer, len(cells), "seeds"))
    return notes


def _grouped(items: list[tuple[str, int]], total: int, unit: str, shown: int = 6) -> str:
    """'262144 frames: every cell' or '3 seeds: a x b, c x d and 4 more'."""
    by_value: dict[int, list[str]] = {}
    for label, value in items:
        by_value.setdefault(value, []).append(label)
    parts = []
    for value, labels in sorted(by_value.items()):
        if len(labels) == total:
            who = "every cell"
        else:
            who = ", ".join(labels[:shown]) + (f" and {len(labels) - shown} more" if len(labels) > shown else "")
        parts.append(f"{value} {unit[:-1] if value == 1 and unit.endswith('s') else unit}: {who}")
    return "; ".join(parts)


def selection_notes(selection) -> list[str]:
    """What the selection left out: runs without points yet, runs of statuses that do not count."""
    notes = []
    if selection.runs_without_points:
        notes.append("no evaluation points yet (not counted): " + ", ".join(selection.runs_without_points))
    if selection.left_out:
        counts = ", ".join(f"{n} {status}" for status, n in sorted(selection.left_out.items()))
        hint = " (add --include-running for running, interrupted and lost runs)"
        notes.append(f"runs not counted: {counts}" + (hint if set(selection.left_out) - {"queued", "failed"} else ""))
    if selection.frames_at is not None:
        notes.append(f"only evaluation points at frames <= {selection.frames_at} (--frames-at)")
    return notes
