"""Table 1 as data: every algorithm is a set of streams over one trainer loop.

A *stream* is one learner's slice of an algorithm: the network it trains, the policy that acts in
its environments while it collects (its *data policy*), the per-sample loss terms it minimises and
the reward terms whose weighted sum it maximises (each with the configuration key of its
coefficient and, for loss terms, an optional per-sample weight), and the window of the frame
budget in which it is active. ELF is two streams (follower, explorer) that read each other's
network (`peer`); Teacher Distill then PPO is two windows over one network.

Nothing here imports torch: `igx algos` prints this table and it *is* the documentation. An
algorithm's names (the paper's, the aliases) and whether Figure 2 shows it come from
`igx.algorithms`, the table the report reads too; this module adds what each one trains. Term
names refer to `igx.agents.terms`, weights to `igx.agents.weights`, data policies to
`igx.agents.policies`; coefficient names are keys of the resolved run configuration, so
`--set entropy_coef=0` changes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from igx.algorithms import AlgorithmName, algorithm_name


@dataclass(frozen=True)
class Term:
    """A named loss or reward term, the config key of its coefficient, an optional sample weight."""

    name: str
    coef: str
    weight: str | None = None


@dataclass(frozen=True)
class Stream:
    name: str
    network: str  # the network this stream trains
    data_policy: str  # "learner" (own network samples), "expert" (privileged expert acts), "switch" (ELF)
    losses: tuple[Term, ...]
    rewards: tuple[Term, ...] = ()
    window: tuple[float | str, float | str] = (0.0, 1.0)  # share of the frame budget; a str is a config key
    peer: str | None = None  # another network this stream reads (ELF's follower <-> explorer)
    immediate_excluded: tuple[str, ...] = ()  # reward terms whose own-step value is removed from advantages


@dataclass(frozen=True)
class NetworkSpec:
    name: str
    aux_policy: bool = False  # ADVISOR's auxiliary imitation head on the shared trunk


@dataclass(frozen=True)
class Algorithm:
    id: str  # a row of igx.algorithms.ALGORITHM_NAMES, which names it
    streams: tuple[Stream, ...]
    coefficients: dict[str, float] = field(default_factory=dict)
    notes: str = ""
    networks: tuple[NetworkSpec, ...] = (NetworkSpec("policy"),)
    deployed: str = "policy"  # the network evaluated and shipped
    shared_trunk_families: tuple[str, ...] = ()  # families whose networks share one trunk

    @property
    def names(self) -> AlgorithmName:
        return algorithm_name(self.id)

    @property
    def paper_name(self) -> str:
        return self.names.paper_name

    @property
    def aliases(self) -> tuple[str, ...]:
        return self.names.aliases

    @property
    def in_figure2(self) -> bool:
        return self.names.in_figure2


PG = Term("ppo_clip", "policy_coef")
VALUE = Term("value_clipped", "value_coef")
ENTROPY = Term("entropy_bonus", "entropy_coef")
EXPERT_CE = Term("expert_ce", "expert_coef")
ENV = Term("env_reward", "true_reward_coef")


def policy_stream(losses, rewards=(), data_policy="learner", **kw) -> Stream:
    return Stream("policy", "policy", data_policy, tuple(losses), tuple(rewards), **kw)


def n_distill_stream(expert_reward: str) -> Stream:
    """N-Distill+R's: PPO with 0.1 CE, reward r + 0.05 x `expert_reward`, whose own step is taken
    out of the advantage after GAE (-H_{t+1} + r_t)."""
    return policy_stream((PG, VALUE, EXPERT_CE, ENTROPY), (ENV, Term(expert_reward, "n_distill_reward_coef")),
                         immediate_excluded=(expert_reward,))


ALGORITHMS: tuple[Algorithm, ...] = (
    Algorithm("ppo",
              streams=(policy_stream((PG, VALUE, ENTROPY), (ENV,)),),
              notes="Table 1's Policy Gradient: PPO on the environment reward; never reads the expert."),
    Algorithm("teacher_distill",
              streams=(policy_stream((EXPERT_CE, ENTROPY), data_policy="expert"),),
              notes="Online behaviour cloning: the expert acts, the learner imitates; no reward."),
    Algorithm("on_policy_distill",
              streams=(policy_stream((EXPERT_CE, ENTROPY)),),
              notes="DAgger-like: the learner acts, the expert labels its states; no reward."),
    Algorithm("on_policy_distill_r",
              coefficients={"expert_coef": 0.1},
              streams=(policy_stream((PG, VALUE, EXPERT_CE, ENTROPY), (ENV,)),),
              notes="PPO plus 0.1 x cross-entropy to the expert on the learner's own states."),
    Algorithm("n_distill_r",
              coefficients={"expert_coef": 0.1, "n_distill_reward_coef": 0.05},
              streams=(n_distill_stream("expert_log_prob"),),
              notes="Reward r - 0.05 CE per env (the original averaged it over envs); the own step's "
                    "CE is removed from the advantage after GAE (-H_{t+1} + r_t)."),
    Algorithm("expert_matching_r",
              coefficients={"matching_coef": 0.1},
              streams=(policy_stream((PG, VALUE, ENTROPY), (ENV, Term("expert_match", "matching_coef"))),),
              notes="Reward r + 0.1 when the action matches the expert's, - 0.1 otherwise."),
    Algorithm("advisor",
              coefficients={"expert_coef": 1.0, "aux_coef": 1.0, "advisor_alpha": 10.0},
              networks=(NetworkSpec("policy", aux_policy=True),),
              streams=(policy_stream((Term("ppo_clip", "policy_coef", "advisor_rl"),
                                      Term("value_clipped", "value_coef", "advisor_rl"),
                                      Term("expert_ce", "expert_coef", "advisor_imitation"),
                                      Term("aux_expert_ce", "aux_coef"), ENTROPY), (ENV,)),),
              notes="w = pi_aux(a_E)^alpha (alpha 10), detached (the original let gradients through): "
                    "imitation weighted by w, PPO and value by 1 - w; the main head is evaluated."),
    Algorithm("elf",
              coefficients={"expert_coef": 1.0, "shaping_coef": 2.0, "follower_ce_coef": 0.1,
                            "winning_threshold": 0.75},
              networks=(NetworkSpec("follower"), NetworkSpec("explorer")),
              deployed="explorer", shared_trunk_families=("vizdoom",),  # the original's ViZDoom ELF
              streams=(
                  Stream("follower", "follower", "switch", (EXPERT_CE, Term("value_clipped", "value_coef", "own_control"), ENTROPY),
                         (ENV,), peer="explorer"),
                  Stream("explorer", "explorer", "learner",
                         (PG, VALUE, ENTROPY, Term("peer_soft_ce", "follower_ce_coef", "peer_gate")),
                         (ENV, Term("peer_value_shaping", "shaping_coef")), peer="follower"),
              ),
              notes="Follower: the explorer acts until a switching time uniform in {0..H-1} (H: mean length "
                    "of the last 16 explorer episodes), then the follower; CE to the expert on every step, value "
                    "only on its own steps. Explorer: PPO on r + 2 (V_F(s') - V_F(s)) (pre-update follower, zero "
                    "on terminal steps) plus 0.1 x soft CE to the follower where V_F > 0.75. Both count frames."),
    Algorithm("teacher_distill_ppo",
              coefficients={"expert_coef": 1.0, "distill_fraction": 0.25},
              streams=(
                  Stream("distill", "policy", "expert", (EXPERT_CE, ENTROPY), window=(0.0, "distill_fraction")),
                  Stream("refine", "policy", "learner", (PG, VALUE, ENTROPY), (ENV,), window=("distill_fraction", 1.0)),
              ),
              notes="Pure Teacher Distill for the first 25% of frames, then PPO from the distilled weights "
                    "with a fresh optimiser and its own envs; the phase follows the frame count, so it survives resume."),
    Algorithm("cosil",
              coefficients={"cosil_coef": 0.05},
              streams=(policy_stream((PG, VALUE, ENTROPY), (ENV, Term("expert_log_prob", "cosil_coef"))),),
              notes="Reward r + 0.05 log pi(a_E | s) per env; no cross-entropy loss. An extra, outside Figure 2."),
    Algorithm("n_distill_r_env_mean",
              coefficients={"expert_coef": 0.1, "n_distill_reward_coef": 0.05},
              streams=(n_distill_stream("expert_log_prob_env_mean"),),
              notes="N-Distill+R as the original code ran it: the 0.05 CE reward of a step is the mean over "
                    "its envs, the same for all of them. An extra, outside Figure 2, to measure the correction."),
)

# Coefficients every algorithm reads (docs/reference.md "Training defaults"); an algorithm's own
# `coefficients` add to or override these.
BASE_COEFFICIENTS: dict[str, float] = {
    "policy_coef": 1.0,
    "value_coef": 0.5,
    "entropy_coef": 0.01,
    "true_reward_coef": 1.0,
    "expert_coef": 1.0,
}
# Family-specific defaults of algorithm coefficients: ELF's gate is 0.5 on ViZDoom (docs/decisions.md
# "ELF's gate threshold").
FAMILY_COEFFICIENTS: dict[str, dict[str, float]] = {"vizdoom": {"winning_threshold": 0.5}}


def concurrent_streams(algo: Algorithm) -> int:
    """How many streams collect in the same update (windows may follow one another)."""
    def bounds(s: Stream) -> tuple[float, float]:
        return tuple(b if isinstance(b, float) else 0.5 for b in s.window)  # config-keyed bounds abut

    starts = {bounds(s)[0] for s in algo.streams}
    return max(sum(1 for s in algo.streams if bounds(s)[0] <= t < bounds(s)[1]) for t in starts)


def algorithm_ids() -> list[str]:
    return [a.id for a in ALGORITHMS]


def figure2_ids() -> list[str]:
    return [a.id for a in ALGORITHMS if a.in_figure2]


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


def used_coefficients(algo: Algorithm) -> set[str]:
    keys = {t.coef for s in algo.streams for t in (*s.losses, *s.rewards)}
    keys |= {b for s in algo.streams for b in s.window if isinstance(b, str)}
    return keys | set(algo.coefficients)


def coefficients_of(algo: Algorithm, family: str | None = None) -> dict[str, float]:
    """The coefficients this algorithm reads, with their defaults."""
    merged = {**BASE_COEFFICIENTS, **algo.coefficients, **FAMILY_COEFFICIENTS.get(family or "", {})}
    return {k: v for k, v in merged.items() if k in used_coefficients(algo)}


def describe(algo: Algorithm) -> dict:
    """The JSON shape of one row of `igx algos --json`."""
    coefs = {**BASE_COEFFICIENTS, **algo.coefficients}

    def terms(items):
        return [{"term": t.name, "coef": t.coef, "value": coefs[t.coef], "weight": t.weight} for t in items]

    return {
        "id": algo.id,
        "paper_name": algo.paper_name,
        "aliases": list(algo.aliases),
        "in_figure2": algo.in_figure2,
        "deployed": algo.deployed,
        "networks": [{"name": n.name, "aux_policy": n.aux_policy} for n in algo.networks],
        "shared_trunk_families": list(algo.shared_trunk_families),
        "coefficients": {k: coefs[k] for k in sorted(used_coefficients(algo))},
        "notes": algo.notes,
        "streams": [
            {
                "name": s.name,
                "network": s.network,
                "data_policy": s.data_policy,
                "peer": s.peer,
                "window": [b if isinstance(b, float) else coefs[b] for b in s.window],
                "losses": terms(s.losses),
                "rewards": terms(s.rewards),
                "immediate_excluded": list(s.immediate_excluded),
            }
            for s in algo.streams
        ],
    }
