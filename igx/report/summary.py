"""`igx compare` without a figure: per-cell final return and AUC, and the aggregates across
environments (IQM, optimality gap, probability that ELF improves on each baseline), all with
stratified-bootstrap intervals.

Every interval's generator is keyed by what it estimates (see `stats.Bootstrap.generator`), so the
claims reuse exactly the bootstrap means the table prints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from igx.report import grid
from igx.report.cells import Cell, primary_cells, protocol_notes
from igx.report.intervals import MeanEstimate, mean_estimate
from igx.report.stats import Bootstrap, Interval, improvement_interval, iqm
from igx.report.stats import optimality_gap, stratified_interval

IMPROVER = "elf"  # the paper's method; the probability of improvement is ELF's over each baseline
METRICS = ("final_return", "auc", "final_success")
CELL_METHOD = ("Student t over seeds with Hall's skewness correction (Welch-type for differences), standard "
               "error floored by the evaluation episodes' noise (return_std^2 / episodes)")


@dataclass
class CellSummary:
    """A cell's per-run scores and the t-based estimate of their mean, per metric.

    Per-cell intervals are Student-t intervals over seeds (skew-corrected), floored by the
    evaluation episodes' own noise (`igx.report.intervals`): a percentile bootstrap over 3 seeds
    is about the range of the seeds and covers far less than its nominal 95%.
    """

    cell: Cell
    bootstrap: Bootstrap

    def per_run(self, metric: str) -> np.ndarray:
        return {"final_return": self.cell.final_returns, "auc": self.cell.auc_returns,
                "final_success": self.cell.final_success}[metric]()

    @cached_property
    def _estimates(self) -> dict[str, MeanEstimate]:
        return {metric: mean_estimate(self.per_run(metric), self.cell.noise_var(metric)) for metric in METRICS}

    def estimate(self, metric: str) -> MeanEstimate:
        return self._estimates[metric]

    def interval(self, metric: str) -> Interval:
        return self.estimate(metric).interval(self.bootstrap.level)

    def to_json(self) -> dict:
        cell = self.cell
        return {"env": cell.env, "algo": cell.algo, "group": cell.group,
                "algo_name": grid.algorithm_style(cell.algo).paper_name,
                "env_name": grid.env_panel(cell.env).paper_name,
                "seeds": list(cell.seeds), "n_seeds": cell.n_seeds, "run_ids": list(cell.run_ids),
                "statuses": list(cell.statuses), "frames": cell.last_frame, "points": len(cell.frames),
                **{metric: self.interval(metric).to_json() for metric in METRICS}}


@dataclass(frozen=True)
class Aggregate:
    algo: str
    tasks: tuple[str, ...]
    runs: int
    iqm: Interval
    optimality_gap: Interval

    def to_json(self) -> dict:
        return {"algo": self.algo, "tasks": list(self.tasks), "runs": self.runs,
                "iqm": self.iqm.to_json(), "optimality_gap": self.optimality_gap.to_json()}


@dataclass(frozen=True)
class Improvement:
    algo: str
    baseline: str
    tasks: tuple[str, ...]
    probability: Interval

    def to_json(self) -> dict:
        return {"algo": self.algo, "baseline": self.baseline, "tasks": list(self.tasks),
                "probability": self.probability.to_json()}


@dataclass
class Comparison:
    summaries: list[CellSummary]
    primary: dict[tuple[str, str], CellSummary]
    aggregates: list[Aggregate]
    improvements: list[Improvement]
    bootstrap: Bootstrap
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"bootstrap": bootstrap_json(self.bootstrap),
                "cells": [s.to_json() for s in self.summaries],
                "aggregates": [a.to_json() for a in self.aggregates],
                "improvements": [i.to_json() for i in self.improvements],
                "notes": list(self.notes)}


def bootstrap_json(bootstrap: Bootstrap) -> dict:
    return {"resamples": bootstrap.resamples, "seed": bootstrap.seed, "level": bootstrap.level,
            "method": "percentile interval, stratified bootstrap (runs resampled within each task)",
            "applies_to": "aggregates (IQM, optimality gap, probability of improvement) and figure bands",
            "cell_method": CELL_METHOD}


def summarise(cells: list[Cell], bootstrap: Bootstrap, notes: list[str] | None = None,
              named_groups: bool = False) -> Comparison:
    """The whole comparison of `cells`; `notes` (about the selection) come first in its notes."""
    summaries = [CellSummary(cell, bootstrap) for cell in cells]
    chosen, choice_notes = primary_cells(cells, named_groups)
    by_cell = {s.cell: s for s in summaries}
    primary = {pair: by_cell[cell] for pair, cell in chosen.items()}
    aggregates, aggregate_notes = aggregate_scores(list(chosen.values()), bootstrap)
    improvements, improvement_notes = improvements_over_baselines(list(chosen.values()), bootstrap)
    all_notes = [*(notes or []), *(n for c in cells for n in c.notes), *choice_notes,
                 *protocol_notes(cells), *aggregate_notes, *improvement_notes]
    return Comparison(summaries, primary, aggregates, improvements, bootstrap, all_notes)


def normalised_tasks(cells: list[Cell]) -> tuple[dict[str, dict[str, np.ndarray]], list[str]]:
    """algo -> env -> per-run normalised final scores; notes for environments without a scale."""
    tasks: dict[str, dict[str, np.ndarray]] = {}
    unscaled = set()
    for cell in cells:
        scores = cell.normalised_finals()
        if scores is None:
            unscaled.add(cell.env)
            continue
        tasks.setdefault(cell.algo, {})[cell.env] = scores
    notes = [f"{env}: no V*_L to normalise by, left out of IQM, optimality gap and probability of "
             "improvement" for env in sorted(unscaled)]
    return tasks, notes


def aggregate_scores(cells: list[Cell], bootstrap: Bootstrap) -> tuple[list[Aggregate], list[str]]:
    """IQM and optimality gap (gamma = 1) of normalised final scores, per algorithm."""
    tasks, notes = normalised_tasks(cells)
    rows = []
    for algo in sorted(tasks, key=grid.algorithm_order):
        envs = sorted(tasks[algo], key=grid.env_order)
        scores = [tasks[algo][env] for env in envs]
        rows.append(Aggregate(
            algo, tuple(envs), sum(len(s) for s in scores),
            stratified_interval(scores, iqm, bootstrap, "iqm", algo),
            stratified_interval(scores, optimality_gap, bootstrap, "optimality_gap", algo)))
    if len({a.tasks for a in rows}) > 1:
        notes.append("algorithms were run on different sets of environments: their IQM and "
                     "optimality gap are over different tasks (see each row's tasks)")
    return rows, notes


def improvements_over_baselines(cells: list[Cell], bootstrap: Bootstrap) -> tuple[list[Improvement], list[str]]:
    """P(ELF > baseline) on normalised final scores, averaged over the tasks both were run on."""
    tasks, _ = normalised_tasks(cells)
    if IMPROVER not in tasks:
        return [], ([f"no {IMPROVER} runs: probability of improvement not computed"] if tasks else [])
    rows = []
    for baseline in sorted(set(tasks) - {IMPROVER}, key=grid.algorithm_order):
        shared = sorted(set(tasks[IMPROVER]) & set(tasks[baseline]), key=grid.env_order)
        if not shared:
            continue
        interval = improvement_interval([tasks[IMPROVER][env] for env in shared],
                                        [tasks[baseline][env] for env in shared],
                                        bootstrap, "improvement", IMPROVER, baseline)
        rows.append(Improvement(IMPROVER, baseline, tuple(shared), interval))
    return rows, []
