"""The atomic comparisons a claim is made of, and how a claim's comparisons become verdicts.

Each part first checks its evidence (`igx.report.evidence`): too few seeds or frames, a
non-default configuration, no runs, or two sides that cannot be compared make it *insufficient
evidence*, with the reason and the `igx run` line that would decide it. A part with enough
evidence is a test of one quantity against a threshold: a cell's mean ("x >= t", "x < t"), or the
difference of two cells' means ("A > B": threshold 0), with a Student-t interval over seeds
(skew-corrected, `igx.report.intervals`). Its two-sided p-value is adjusted with Holm-Bonferroni over the claim's
comparisons (a claim of 24 comparisons is not decided by any one of them at 95%); a part is
decided when its adjusted p < 0.05, which for a single comparison is exactly "the 95% interval
lies strictly above (or below) the threshold" (docs/decisions.md "A claim's verdict").
"""

from __future__ import annotations

from dataclasses import dataclass, field

from igx.report import grid
from igx.report.evidence import Gates, cell_facts, mismatches, run_command, shortfalls
from igx.report.intervals import MeanEstimate, holm
from igx.report.stats import Interval
from igx.report.summary import CellSummary

SUPPORTED, CONTRADICTED, INCONCLUSIVE = "supported", "contradicted", "inconclusive"
INSUFFICIENT = "insufficient evidence"
VERDICTS = (SUPPORTED, CONTRADICTED, INCONCLUSIVE, INSUFFICIENT)
ALPHA = 0.05  # family-wise error of a claim's comparisons
METRIC_WORDS = {"final_return": "final", "auc": "AUC", "final_success": "final success"}
# How a decided test reads: "above" is supported when the quantity lies above its threshold,
# "below" when it lies below, "not_above" (G2) unless it lies above.
ABOVE, BELOW, NOT_ABOVE = "above", "below", "not_above"

Evidence = dict[tuple[str, str], CellSummary]  # (env, algo) -> the cell a claim rests on


@dataclass(frozen=True)
class Context:
    evidence: Evidence
    gates: Gates
    level: float = 0.95


@dataclass
class PartResult:
    text: str
    verdict: str | None  # None until the claim's family of tests is decided
    interval: Interval | None = None
    threshold: float | None = None
    cells: list[dict] = field(default_factory=list)  # evidence.cell_facts + the metric's estimate
    missing: list[str] = field(default_factory=list)  # "algo on env" without runs
    reasons: list[str] = field(default_factory=list)  # why the evidence is insufficient
    commands: list[str] = field(default_factory=list)  # `igx run` lines that would decide it
    p_value: float | None = None
    p_holm: float | None = None
    tested: MeanEstimate | None = None  # the quantity tested against `threshold`
    rule: str = ABOVE
    statistical: bool = True  # one of the claim's family of tests (not an exact fact)
    used: list = field(default_factory=list)  # the Cells behind a test (for "reduced: ...")

    def to_json(self) -> dict:
        return {"text": self.text, "verdict": self.verdict,
                "interval": None if self.interval is None else self.interval.to_json(),
                "threshold": self.threshold, "p_value": self.p_value, "p_holm": self.p_holm,
                "cells": self.cells, "missing": self.missing, "reasons": self.reasons, "commands": self.commands}


def name(algo: str) -> str:
    return grid.algorithm_style(algo).paper_name


def env_name(env: str) -> str:
    return grid.env_panel(env).paper_name


def facts(summary: CellSummary, metric: str) -> dict:
    return {**cell_facts(summary.cell), "metric": metric, "estimate": summary.estimate(metric).estimate}


def insufficient(text: str, threshold: float | None, context: Context,
                 pairs: tuple[tuple[str, str], ...]) -> PartResult:
    """A part without enough evidence: what is missing or short, and the commands to fix it (new
    runs take the evaluation schedule of a side that passes the gates, so the two can be compared)."""
    reasons, commands, missing, cells = [], [], [], []
    sound = [context.evidence[pair] for pair in pairs
             if pair in context.evidence and not shortfalls(context.evidence[pair].cell, context.gates)]
    like = sound[0].cell if sound else None
    for env, algo in pairs:
        summary = context.evidence.get((env, algo))
        if summary is None:
            missing.append(f"{algo} on {env}")
            reasons.append(f"no runs of {algo} on {env}")
            commands.append(run_command(env, algo, context.gates, None, like))
            continue
        cells.append(cell_facts(summary.cell))
        short = shortfalls(summary.cell, context.gates)
        if short:
            reasons += short
            commands.append(run_command(env, algo, context.gates, summary.cell, like))
    return PartResult(text, INSUFFICIENT, threshold=threshold, cells=cells, missing=missing,
                      reasons=reasons, commands=commands)


def short_of_gates(context: Context, pairs: tuple[tuple[str, str], ...]) -> bool:
    return any((pair not in context.evidence) or shortfalls(context.evidence[pair].cell, context.gates)
               for pair in pairs)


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

    def evaluate(self, context: Context) -> PartResult:
        pairs = ((self.env, self.algo),)
        if short_of_gates(context, pairs):
            return insufficient(self.describe(), self.threshold, context, pairs)
        summary = context.evidence[pairs[0]]
        tested = summary.estimate(self.metric)
        return PartResult(self.describe(), None, tested.interval(context.level), self.threshold,
                          [facts(summary, self.metric)], tested=tested,
                          rule=ABOVE if self.op == ">=" else BELOW, used=[summary.cell])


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

    def evaluate(self, context: Context) -> PartResult:
        pairs = ((self.env, self.better), (self.env, self.worse))
        better, worse = (context.evidence.get(pair) for pair in pairs)
        if short_of_gates(context, pairs):
            return insufficient(self.describe(), 0.0, context, pairs)
        differ = mismatches(better.cell, worse.cell)
        if differ:
            # rerun the side that is not at the paper's budget, like the side that is
            redo, like = (worse, better) if at_budget(better) or not at_budget(worse) else (better, worse)
            command = run_command(self.env, redo.cell.algo, context.gates, None, like.cell)
            return PartResult(self.describe(), INSUFFICIENT, threshold=0.0, reasons=differ, commands=[command],
                              cells=[cell_facts(better.cell), cell_facts(worse.cell)])
        tested = better.estimate(self.metric).minus(worse.estimate(self.metric))
        return PartResult(self.describe(), None, tested.interval(context.level), 0.0,
                          [facts(better, self.metric), facts(worse, self.metric)], tested=tested,
                          rule=ABOVE, used=[better.cell, worse.cell])


def at_budget(summary: CellSummary) -> bool:
    protocol = grid.paper_protocol(summary.cell.env)
    return protocol is not None and summary.cell.frames_total == protocol[0]


@dataclass(frozen=True)
class NotAbove:
    """G2: a learned policy's final return may not exceed `bound` beyond its interval."""

    env: str
    algo: str
    bound: float

    def describe(self) -> str:
        return f"{name(self.algo)} final not above V*_L = {self.bound:.4f} on {env_name(self.env)}"

    def evaluate(self, context: Context) -> PartResult:
        pairs = ((self.env, self.algo),)
        if short_of_gates(context, pairs):
            return insufficient(self.describe(), self.bound, context, pairs)
        summary = context.evidence[pairs[0]]
        tested = summary.estimate("final_return")
        return PartResult(self.describe(), None, tested.interval(context.level), self.bound,
                          [facts(summary, "final_return")], tested=tested, rule=NOT_ABOVE, used=[summary.cell])


@dataclass(frozen=True)
class ExactGap:
    """G1 on one environment: V_E = V*_L (`equal`) or V_E > V*_L, from the exact values."""

    env: str
    equal: bool
    tolerance: float = 1e-9

    def describe(self) -> str:
        return f"V_E {'=' if self.equal else '>'} V*_L on {env_name(self.env)}"

    def evaluate(self, context: Context) -> PartResult:
        v_expert, v_optimal = grid.expert_value(self.env), grid.agent_optimal_value(self.env)
        if v_expert is None or v_optimal is None:
            return PartResult(self.describe(), INSUFFICIENT, reasons=[f"no exact values of {self.env}"],
                              statistical=False)
        gap = v_expert - v_optimal
        holds = abs(gap) <= self.tolerance if self.equal else gap > self.tolerance
        text = f"{self.describe()} (V_E = {v_expert:.4f}, V*_L = {v_optimal:.4f}, gap {gap:.4f})"
        exact = Interval(gap, gap, gap, 1.0, 0, 0)  # exact: no sampling, zero width
        return PartResult(text, SUPPORTED if holds else CONTRADICTED, exact, 0.0, statistical=False)


def decide(parts: list[PartResult], alpha: float = ALPHA) -> None:
    """Holm-Bonferroni over the claim's statistical parts (an insufficient one counts with p = 1,
    so the family does not shrink because evidence is missing), then each tested part's verdict."""
    family = [part for part in parts if part.statistical]
    for part in family:
        if part.tested is not None:
            part.p_value = part.tested.p_value(part.threshold)
    adjusted = holm([part.p_value if part.p_value is not None else 1.0 for part in family]) if family else []
    for part, p_holm in zip(family, adjusted):
        if part.tested is None:
            continue
        part.p_holm = p_holm
        part.verdict = rule_verdict(part.rule, p_holm < alpha, part.tested.estimate > part.threshold)


def rule_verdict(rule: str, decided: bool, above: bool) -> str:
    if rule == NOT_ABOVE:
        return CONTRADICTED if decided and above else SUPPORTED
    if not decided:
        return INCONCLUSIVE
    return SUPPORTED if above == (rule == ABOVE) else CONTRADICTED


def combine(parts: list[PartResult]) -> str:
    """A claim is contradicted by any contradicted part (its evidence passed the gates); otherwise
    insufficient while any part is (or when it has no parts at all), supported when every part
    is, inconclusive otherwise."""
    verdicts = [part.verdict for part in parts]
    if CONTRADICTED in verdicts:
        return CONTRADICTED
    if not verdicts or INSUFFICIENT in verdicts:
        return INSUFFICIENT
    if all(v == SUPPORTED for v in verdicts):
        return SUPPORTED
    return INCONCLUSIVE
