"""The algorithms by name: the one table of ids, the paper's names and the accepted aliases.

`igx.agents.spec` (what each algorithm trains) and `igx.report` (how figures, tables and claims
name it) both read this table, so a name is written once. It imports nothing: the report, which
never imports `igx.agents` or torch (docs/design.md "Dependency rules"), may import it.

Paper names are Table 1's, written as the paper's results write them ("N-Distill+R" for Table 1's
"N-Distill +R"), with one exception: PPO, which Table 1 calls "Policy Gradient" and Section 6 and
Appendix D call "PPO". The text also writes "ELF Distillation" and "ELF Distill" for ELF, and
Section 5 "Teacher Distill + PPO" for Teacher Distill then PPO (Appendix D's name). The order of
this table is the order of igx's Figure 2 legend, of `igx algos` and of every comparison table.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class AlgorithmName:
    id: str
    paper_name: str
    aliases: tuple[str, ...] = ()  # further names `--algo` accepts (the authors' code's among them)
    in_figure2: bool = True  # one of the nine algorithms of Figure 2 (and so of the claims)


ALGORITHM_NAMES: tuple[AlgorithmName, ...] = (
    AlgorithmName("ppo", "PPO", ("pg",)),
    AlgorithmName("teacher_distill", "Teacher Distill", ("bc",)),
    AlgorithmName("on_policy_distill", "On-Policy Distill", ("dagger",)),
    AlgorithmName("on_policy_distill_r", "On-Policy Distill+R", ("on_policy_distill_plus_r",)),
    AlgorithmName("n_distill_r", "N-Distill+R", ("n_distill_plus_r",)),
    AlgorithmName("expert_matching_r", "Expert Matching Reward+R", ("expert_matching_reward_plus_r",)),
    AlgorithmName("advisor", "ADVISOR"),
    AlgorithmName("elf", "ELF", ("fe",)),
    AlgorithmName("teacher_distill_ppo", "Teacher Distill then PPO", ("bc_then_ppo",)),
    # docs/decisions.md "COSIL is an extra outside Figure 2"
    AlgorithmName("cosil", "COSIL (extra, not in Table 1)", in_figure2=False),
    # docs/decisions.md "N-Distill+R's reward is per environment": the original's, for the ablation
    AlgorithmName("n_distill_r_env_mean", "N-Distill+R, reward averaged over envs (extra)", in_figure2=False),
)
_BY_ID = {name.id: name for name in ALGORITHM_NAMES}


def algorithm_name(algo: str) -> AlgorithmName:
    """The names of the algorithm with id `algo`; KeyError for an id the table does not hold."""
    return _BY_ID[algo]


def figure2_ids() -> list[str]:
    """The nine algorithms of Figure 2, in its legend's order."""
    return [name.id for name in ALGORITHM_NAMES if name.in_figure2]
