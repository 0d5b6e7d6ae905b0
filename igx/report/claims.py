"""Every claim of the paper, as atomic comparisons evaluated against the registry's runs.

The statements are the paper's claims (docs/reference.md "The paper's claims") in a form a program
can check; each one's `parts` spell out the comparisons it
stands for. Claims rest on one configuration group per (environment, algorithm) (the one the
comparison's aggregates use) and only on the nine algorithms of the Figure-2 grid (COSIL is in
no claim). G1 needs no runs: it checks the exact values of `environments`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import environments
from igx.report import grid
from igx.report.cells import protocol_notes
from igx.report.stats import Bootstrap
from igx.report.summary import Comparison, bootstrap_json
from igx.report.evidence import Gates, protocol_shortfall
from igx.report.verdicts import ALPHA, INSUFFICIENT, Context, ExactGap, NotAbove, Ordering, PartResult, Threshold
from igx.report.verdicts import combine, decide

PPO, TD, OPD, OPDR, NDR = "ppo", "teacher_distill", "on_policy_distill", "on_policy_distill_r", "n_distill_r"
EMR, ADVISOR, ELF, TDPPO = "expert_matching_r", "advisor", "elf", "teacher_distill_ppo"
REACH_MARGIN = 0.05  # "reaches V*" = final >= V* - 0.05
EQUAL_GAP_ENVS = ("single_branch", "example_1")  # G1: where the expert's path is agent-optimal
FINAL, AUC, SUCCESS = "final_return", "auc", "final_success"


def others(*excluded: str) -> list[str]:
    """The Figure-2 grid's algorithms other than `excluded`."""
    return [algo for algo in grid.grid_algorithm_ids() if algo not in excluded]


def minigrid_maps() -> list[str]:
    return [panel.id for panel in grid.figure2_panels() if panel.family == grid.MINIGRID]


def reach_threshold(env: str) -> float:
    """V* - 0.05, rounded so that 0.98 - 0.05 reads 0.93 and not 0.9299999999999999."""
    return round(grid.agent_optimal_value(env) - REACH_MARGIN, 10)


def reaches(env: str, algo: str) -> Threshold:
    target = reach_threshold(env)
    return Threshold(env, algo, FINAL, ">=", target, f"V* - 0.05 = {target:.2f}")


def falls_short(env: str, algo: str) -> Threshold:
    target = reach_threshold(env)
    return Threshold(env, algo, FINAL, "<", target, f"V* - 0.05 = {target:.2f}")


def beats_all(env: str, algo: str, rivals: list[str], metric: str = FINAL) -> list[Ordering]:
    return [Ordering(env, algo, rival, metric) for rival in rivals]


def m1() -> list:
    parts = [Threshold("single_branch", TD, FINAL, ">=", 0.5)]
    return parts + [Threshold(env, TD, FINAL, "<", 0.5) for env in minigrid_maps() if env != "single_branch"]


def m4_m5(loser: str) -> list:
    return [Ordering(env, winner, loser, FINAL) for env in ("backtrack_1", "backtrack_2")
            for winner in (ELF, ADVISOR, OPDR, NDR)]


def v1() -> list:
    room = "monster_room_1"
    parts = [Threshold(room, algo, SUCCESS, ">=", 0.75) for algo in (ELF, ADVISOR)]
    return parts + [Ordering(room, leader, rival, SUCCESS) for rival in others(ELF, ADVISOR)
                    for leader in (ELF, ADVISOR)]


def g1() -> list:
    exact = [info for info in environments.list_envs()
             if info.v_expert is not None and info.v_agent_optimal is not None]
    return [ExactGap(info.id, equal=info.id in EQUAL_GAP_ENVS) for info in exact]


def g2(comparison: Comparison) -> list:
    return [NotAbove(env, algo, grid.agent_optimal_value(env)) for (env, algo) in comparison.primary
            if algo in grid.grid_algorithm_ids() and not grid.uses_success_rate(env)
            and grid.agent_optimal_value(env) is not None]


@dataclass(frozen=True)
class Claim:
    id: str
    text: str  # the claim as igx states it: what `igx compare --claims` prints
    parts: Callable[[Comparison], list]


CLAIMS: tuple[Claim, ...] = (
    Claim("S1", "Example I: Teacher Distill and On-Policy Distill reach V* (final >= V* - 0.05).",
          lambda c: [reaches("example_1", TD), reaches("example_1", OPD)]),
    Claim("S2", "Example II: Teacher Distill falls short of V* (final < V* - 0.05); On-Policy Distill reaches V*.",
          lambda c: [falls_short("example_2", TD), reaches("example_2", OPD)]),
    Claim("S3", "Example III: Teacher Distill and On-Policy Distill fall short of V*; ELF reaches V*.",
          lambda c: [falls_short("example_3", TD), falls_short("example_3", OPD), reaches("example_3", ELF)]),
    Claim("S4", "Example IV (Appendix E): ADVISOR falls short of V*; ELF reaches V*.",
          lambda c: [falls_short("example_4", ADVISOR), reaches("example_4", ELF)]),
    Claim("M1", "Single Branch: Teacher Distill final >= 0.5; on every other map Teacher Distill final < 0.5.",
          lambda c: m1()),
    Claim("M2", "Single Branch: PPO's AUC < ELF's AUC (PPO gets there, but later).",
          lambda c: [Ordering("single_branch", ELF, PPO, AUC)]),
    Claim("M3", "Single Branch: Expert Matching Reward+R final < 0.5 (it learns a reward loop).",
          lambda c: [Threshold("single_branch", EMR, FINAL, "<", 0.5)]),
    Claim("M4", "Backtrack 1 and 2: On-Policy Distill final < each of ELF, ADVISOR, On-Policy Distill+R, N-Distill+R.",
          lambda c: m4_m5(OPD)),
    Claim("M5", "Backtrack 1 and 2: PPO final < each of ELF, ADVISOR, On-Policy Distill+R, N-Distill+R.",
          lambda c: m4_m5(PPO)),
    Claim("M6", "Backtrack 1 and 2: ELF, ADVISOR, On-Policy Distill+R and N-Distill+R each final >= 0.75.",
          lambda c: [Threshold(env, algo, FINAL, ">=", 0.75) for env in ("backtrack_1", "backtrack_2")
                     for algo in (ELF, ADVISOR, OPDR, NDR)]),
    Claim("M7", "Early Explore 1, 2 and 3: ELF final > every other algorithm's.",
          lambda c: [p for env in ("early_explore_1", "early_explore_2", "early_explore_3")
                     for p in beats_all(env, ELF, others(ELF))]),
    Claim("M8", "Early Explore 1: ADVISOR final >= 0.75. Early Explore 2 and 3: ADVISOR final < ELF final.",
          lambda c: [Threshold("early_explore_1", ADVISOR, FINAL, ">=", 0.75),
                     Ordering("early_explore_2", ELF, ADVISOR, FINAL), Ordering("early_explore_3", ELF, ADVISOR, FINAL)]),
    Claim("M9", "Late Explore: ELF and ADVISOR each final > every algorithm other than the two of them.",
          lambda c: [p for algo in (ELF, ADVISOR) for p in beats_all("late_explore", algo, others(ELF, ADVISOR))]),
    Claim("M10", "Open: ELF final > every other algorithm's; ADVISOR final > every algorithm but ELF.",
          lambda c: beats_all("open", ELF, others(ELF)) + beats_all("open", ADVISOR, others(ELF, ADVISOR))),
    Claim("V1", "Monster Room 1: ELF and ADVISOR final success >= 0.75; every other algorithm below both.",
          lambda c: v1()),
    Claim("V2", "Monster Room 2: ELF final success > every other algorithm's.",
          lambda c: beats_all("monster_room_2", ELF, others(ELF), SUCCESS)),
    Claim("G1", "The expert's exact value is never below the agent-optimal exact value (V_E >= V*_L). They "
          "are equal on Single Branch and Example I, where the expert's path is also the agent-optimal path; "
          "everywhere else V_E > V*_L: the expert is impossibly good.", lambda c: g1()),
    Claim("G2", "No learned policy's final return exceeds V*_L beyond its confidence interval (a check on igx "
          "itself: a learner that beats the agent-optimal value has access it should not have).", g2),
)


@dataclass
class ClaimResult:
    id: str
    text: str
    verdict: str  # one of verdicts.VERDICTS
    parts: list[PartResult]
    warnings: list[str] = field(default_factory=list)
    reduced: str | None = None  # "3 seeds, 524288 frames": a verdict reached below the paper's protocol

    @property
    def verdict_text(self) -> str:
        """The verdict as shown: 'supported (reduced: 3 seeds)' below the paper's full protocol."""
        return f"{self.verdict} (reduced: {self.reduced})" if self.reduced else self.verdict

    @property
    def commands(self) -> list[str]:
        """The `igx run` lines that would give its insufficient parts enough evidence."""
        return list(dict.fromkeys(c for part in self.parts if part.verdict == INSUFFICIENT for c in part.commands))

    def counts(self) -> dict[str, int]:
        tally: dict[str, int] = {}
        for part in self.parts:
            tally[part.verdict] = tally.get(part.verdict, 0) + 1
        return tally

    def to_json(self) -> dict:
        return {"id": self.id, "text": self.text, "verdict": self.verdict_text, "outcome": self.verdict,
                "reduced": self.reduced, "counts": self.counts(), "commands": self.commands,
                "parts": [p.to_json() for p in self.parts], "warnings": self.warnings}


@dataclass
class ClaimsReport:
    results: list[ClaimResult]
    bootstrap: Bootstrap
    notes: list[str]
    gates: Gates = field(default_factory=Gates)

    def to_json(self) -> dict:
        return {"bootstrap": bootstrap_json(self.bootstrap), "gates": self.gates.to_json(),
                "family_wise_alpha": ALPHA, "method": METHOD,
                "claims": [r.to_json() for r in self.results], "notes": self.notes}


METHOD = ("each comparison: Student t over seeds with a skewness correction (Welch-type for a difference), "
          "floored by evaluation-episode noise; a claim's comparisons: Holm-Bonferroni at family-wise 5% (an insufficient one counts "
          "as p = 1)")


def evaluate_claims(comparison: Comparison, gates: Gates | None = None) -> ClaimsReport:
    """Every claim against the comparison's cells (one group per (env, algo))."""
    gates = gates or Gates()
    results = [evaluate_claim(claim, comparison, gates) for claim in CLAIMS]
    return ClaimsReport(results, comparison.bootstrap, list(comparison.notes), gates)


def evaluate_claim(claim: Claim, comparison: Comparison, gates: Gates | None = None) -> ClaimResult:
    gates = gates or Gates()
    evidence = {pair: s for pair, s in comparison.primary.items() if pair[1] in grid.grid_algorithm_ids()}
    context = Context(evidence, gates, comparison.bootstrap.level)
    parts = [part.evaluate(context) for part in claim.parts(comparison)]
    decide(parts)
    verdict = combine(parts)
    used = [cell for part in parts if part.verdict != INSUFFICIENT for cell in part.used]
    reduced = protocol_shortfall(used) if verdict != INSUFFICIENT else None
    cited = {(c["env"], c["algo"]) for part in parts for c in part.cells}
    warnings = protocol_notes([evidence[pair].cell for pair in sorted(cited) if pair in evidence])
    return ClaimResult(claim.id, claim.text, verdict, parts, warnings, reduced)
