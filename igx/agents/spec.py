"""Table 1 as data: every algorithm is a set of streams over one trainer loop.

A *stream* is one learner's slice of the algorithm: which network it trains, which policy acts in
its environments while it collects (its *data policy*), the per-sample loss terms it minimises and
the reward terms whose weighted sum is the reward it maximises, each with the name of the
coefficient that weighs it, and the window of the frame budget in which it is active.

Nothing here imports torch: ``igx algos`` prints this table and it *is* the documentation. Term
names refer to the functions in ``igx.agents.terms``; coefficient names refer to keys of the
resolved run configuration (so ``--set entropy_coef=0.0`` changes them).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Term:
    """A named loss or reward term and the configuration key of its coefficient."""

    name: str
    coef: str


@dataclass(frozen=True)
class Stream:
    name: str
    network: str  # which network of the run this stream trains ("policy")
    data_policy: str  # "learner": the stream's own network samples; "expert": the privileged expert acts
    losses: tuple[Term, ...]
    rewards: tuple[Term, ...] = ()
    window: tuple[float, float] = (0.0, 1.0)  # active share of the frame budget [start, end)

    @property
    def uses_reward(self) -> bool:
        return bool(self.rewards)


@dataclass(frozen=True)
class Algorithm:
    id: str
    paper_name: str
    streams: tuple[Stream, ...]
    coefficients: dict[str, float] = field(default_factory=dict)  # defaults that differ per algorithm
    aliases: tuple[str, ...] = ()
    in_figure2: bool = True
    notes: str = ""


PPO_LOSSES = (
    Term("ppo_clip", "policy_coef"),
    Term("value_clipped", "value_coef"),
    Term("entropy_bonus", "entropy_coef"),
)
ENV_REWARD = (Term("env_reward", "true_reward_coef"),)

ALGORITHMS: tuple[Algorithm, ...] = (
    Algorithm(
        id="ppo",
        paper_name="Policy Gradient (PPO)",
        aliases=("pg",),
        streams=(Stream("policy", "policy", "learner", PPO_LOSSES, ENV_REWARD),),
        notes="PPO on the environment reward; no expert.",
    ),
)

# Coefficients every algorithm reads (original-implementation.md §3.1); an algorithm's own
# `coefficients` override these.
BASE_COEFFICIENTS: dict[str, float] = {
    "policy_coef": 1.0,
    "value_coef": 0.5,
    "entropy_coef": 0.01,
    "true_reward_coef": 1.0,
}


def concurrent_streams(algo: Algorithm) -> int:
    """How many streams collect in the same update (windows may follow one another)."""
    starts = {s.window[0] for s in algo.streams}
    return max(sum(1 for s in algo.streams if s.window[0] <= t < s.window[1]) for t in starts)


def algorithm_ids() -> list[str]:
    return [a.id for a in ALGORITHMS]


def lookup_table() -> dict[str, Algorithm]:
    """Every accepted name (ids and aliases) to its algorithm."""
    table: dict[str, Algorithm] = {}
    for algo in ALGORITHMS:
        for name in (algo.id, *algo.aliases):
            table[name] = algo
    return table


def get_algorithm(name: str) -> Algorithm:
    """The algorithm called `name` (id or alias); KeyError otherwise."""
    return lookup_table()[name.strip().lower()]


def coefficients_of(algo: Algorithm) -> dict[str, float]:
    return {**BASE_COEFFICIENTS, **algo.coefficients}


def describe(algo: Algorithm) -> dict:
    """The JSON shape of one row of `igx algos --json`."""
    coefs = coefficients_of(algo)
    return {
        "id": algo.id,
        "paper_name": algo.paper_name,
        "aliases": list(algo.aliases),
        "in_figure2": algo.in_figure2,
        "notes": algo.notes,
        "streams": [
            {
                "name": s.name,
                "network": s.network,
                "data_policy": s.data_policy,
                "window": list(s.window),
                "losses": [{"term": t.name, "coef": t.coef, "value": coefs[t.coef]} for t in s.losses],
                "rewards": [{"term": t.name, "coef": t.coef, "value": coefs[t.coef]} for t in s.rewards],
            }
            for s in algo.streams
        ],
    }
