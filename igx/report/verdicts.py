"""The atomic comparisons a claim is made of, and how each turns an interval into a verdict.

Semantics (paper-claims.md): "A > B" is supported when the 95% interval of (final A - final B),
the difference of independent bootstrap means stratified by run, lies above 0, contradicted when
below 0, inconclusive otherwise. "x >= t" is supported when the interval of x lies at or above t,
contradicted when below t, inconclusive when it straddles t; "x < t" is its mirror image. A part
whose runs are missing has no data.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from igx.report import grid
from igx.report.stats import Bootstrap, Interval
from igx.report.summary import CellSummary

SUPPORTED, CONTRADICTED, INCONCLUSIVE, NO_DATA = "supported", "contradicted", "inconclusive", "no data"
VERDICTS = (SUPPORTED, CONTRADICTED, INCONCLUSIVE, NO_DATA)
METRIC_WORDS = {"final_return": "final", "auc": "AUC", "final_success": "final success"}

Evidence = dict[tuple[str, str], CellSummary]  # (env, algo) -> the cell a claim rests on


@dataclass
class PartResult:
    text: str
    verdict: str
    interval: Interval | None = None
    threshold: float | None = None
    cells: list[dict] = field(default_factory=list)  # env, algo, group, seeds, frames, estimate
    missing: list[str] = field(default_factory=list)  # "algo on env" without runs

    def to_json(self) -> dict:
        return {"text": self.text, "verdict": self.verdict,
                "interval": None if self.interval is None else self.interval.to_json(),
                "threshold": self.threshold, "cells": self.cells, "missing": self.missing}


def name(algo: str) -> str:
    return grid.algorithm_style(algo).paper_name


def env_name(env: str) -> str:
    return grid.env_panel(env).paper_name


def cell_facts(summary: CellSummary, metric: str) -> dict:
    cell = summary.cell
    return {"env": cell.env, "algo": cell.algo, "group": cell.group, "seeds": cell.n_seeds,
            "frames": cell.last_frame, "metric": metric, "estimate": summary.interval(metric).estimate}


def lookup(evidence: Evidence, env: str, algos: tuple[str, ...]) -> tuple[list[CellSummary], list[str]]:
    found = [evidence[(env, algo)] for algo in algos if (env, algo) in evidence]
    missing = [f"{algo} on {env}" for algo in algos if (env, algo) not in evidence]
    return found, missing


@dataclass(frozen=True)
class Threshold:
    """`algo`'s metric on `env` compared with a fixed threshold: ">=" or "<"."""

    env: str
    algo: str
    metric: str
    op: str
    threshold: float
    threshold_text: str = ""

    def describe(self) -> str:
        shown = self.threshold_text or f"{self.threshold:g}"
        return f"{name(self.algo)} {METRIC_WORDS[self.metric]} {self.op} {shown} on {env_name(self.env)}"

    def evaluate(self, evidence: Evidence, bootstrap: Bootstrap) -> PartResult:
        found, missing = lookup(evidence, self.env, (self.algo,))
        if missing:
            return PartResult(self.describe(), NO_DATA, threshold=self.threshold, missing=missing)
        interval = found[0].interval(self.metric)
        at_or_above = interval.low >= self.threshold
        below = interval.high < self.threshold
        if self.op == ">=":
            verdict = SUPPORTED if at_or_above else CONTRADICTED if below else INCONCLUSIVE
        else:
            verdict = SUPPORTED if below else CONTRADICTED if at_or_above else INCONCLUSIVE
        return PartResult(self.describe(), verdict, interval, self.threshold,
                          [cell_facts(found[0], self.metric)])


@dataclass(frozen=True)
class Ordering:
    """`better`'s metric on `env` exceeds `worse`'s: the interval of the difference above 0."""

    env: str
    better: str
    worse: str
    metric: str

    def describe(self) -> str:
        word = METRIC_WORDS[self.metric]
        return f"{name(self.better)} {word} > {name(self.worse)} {word} on {env_name(self.env)}"

    def evaluate(self, evidence: Evidence, bootstrap: Bootstrap) -> PartResult:
        found, missing = lookup(evidence, self.env, (self.better, self.worse))
        if missing:
            return PartResult(self.describe(), NO_DATA, threshold=0.0, missing=missing,
                              cells=[cell_facts(s, self.metric) for s in found])
        better, worse = found
        estimate = better.interval(self.metric).estimate - worse.interval(self.metric).estimate
        interval = bootstrap.interval(estimate, better.samples(self.metric) - worse.samples(self.metric))
        verdict = SUPPORTED if interval.low > 0 else CONTRADICTED if interval.high < 0 else INCONCLUSIVE
        return PartResult(self.describe(), verdict, interval, 0.0,
                          [cell_facts(better, self.metric), cell_facts(worse, self.metric)])


@dataclass(frozen=True)
class NotAbove:
    """G2: a learned policy's final return may not exceed `bound` beyond its interval."""

    env: str
    algo: str
    bound: float

    def describe(self) -> str:
        return f"{name(self.algo)} final not above V*_L = {self.bound:.4f} on {env_name(self.env)}"

    def evaluate(self, evidence: Evidence, bootstrap: Bootstrap) -> PartResult:
        found, missing = lookup(evidence, self.env, (self.algo,))
        if missing:
            return PartResult(self.describe(), NO_DATA, threshold=self.bound, missing=missing)
        interval = found[0].interval("final_return")
        verdict = CONTRADICTED if interval.low > self.bound else SUPPORTED
        return PartResult(self.describe(), verdict, interval, self.bound,
                          [cell_facts(found[0], "final_return")])


@dataclass(frozen=True)
class ExactGap:
    """G1 on one environment: V_E = V*_L (`equal`) or V_E > V*_L, from the exact values."""

    env: str
    equal: bool
    tolerance: float = 1e-9

    def describe(self) -> str:
        return f"V_E {'=' if self.equal else '>'} V*_L on {env_name(self.env)}"

    def evaluate(self, evidence: Evidence, bootstrap: Bootstrap) -> PartResult:
        v_expert, v_optimal = grid.expert_value(self.env), grid.agent_optimal_value(self.env)
        if v_expert is None or v_optimal is None:
            return PartResult(self.describe(), NO_DATA, missing=[f"exact values of {self.env}"])
        gap = v_expert - v_optimal
        holds = abs(gap) <= self.tolerance if self.equal else gap > self.tolerance
        text = f"{self.describe()} (V_E = {v_expert:.4f}, V*_L = {v_optimal:.4f}, gap {gap:.4f})"
        exact = Interval(gap, gap, gap, 1.0, 0, bootstrap.seed)  # exact: no sampling, zero width
        return PartResult(text, SUPPORTED if holds else CONTRADICTED, exact, 0.0)


def combine(parts: list[PartResult]) -> str:
    """A claim is contradicted by any contradicted part, supported when every part is, has no data
    when no part has any, and is inconclusive otherwise (straddling or partly missing)."""
    verdicts = [part.verdict for part in parts]
    if not verdicts or all(v == NO_DATA for v in verdicts):
        return NO_DATA
    if CONTRADICTED in verdicts:
        return CONTRADICTED
    if all(v == SUPPORTED for v in verdicts):
        return SUPPORTED
    return INCONCLUSIVE
