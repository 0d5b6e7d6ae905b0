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
from igx.report.stats import Bootstrap, Interval, improvement_interval, iqm, mean_samples
from igx.report.stats import optimality_gap, stratified_interval

IMPROVER = "elf"  # the paper's method; the probability of improvement is ELF's over each baseline
METRICS = ("final_return", "auc", "final_success")


@dataclass
class CellSummary:
    """A cell's per-run scores and the bootstrap distribution of their mean, per metric."""

    cell: Cell
    bootstrap: Bootstrap

    def per_run(self, metric: str) -> np.ndarray:
        return {"final_return": self.cell.final_returns, "auc": self.cell.auc_returns,
                "final_success": self.cell.final_success}[metric]()

    @cached_property
    def _samples(self) -> dict[str, np.ndarray]:
        key = (self.cell.env, self.cell.algo, self.cell.group)
        return {metric: mean_samples(self.per_run(metric), self.bootstrap, metric, *key) for metric in METRICS}

    def samples(self, metric: str) -> np.ndarray:
        """Bootstrap means (resamples,) of the metric over the cell's runs."""
        return self._samples[metric]

    def interval(self, metric: str) -> Interval:
        return self.bootstrap.interval(float(self.per_run(metric).mean()), self.samples(metric))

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
            "method": "percentile interval, stratified bootstrap (runs resampled within each task)"}


def summarise(cells: list[Cell], bootstrap: Bootstrap, notes: list[str] | None = None) -> Comparison:
    """The whole comparison of `cells`; `notes` (about the selection) come first in its notes."""
    summaries = [CellSummary(cell, bootstrap) for cell in cells]
    chosen, choice_notes = primary_cells(cells)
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
