"""The claim evaluator on constructed registries: evidence gates, reduced verdicts, comparable cells,
Holm over a claim's comparisons, the threshold semantics, G1 and G2."""

import pytest

import environments
from igx.bench.registry_fill import add_run
from igx.cli.compare import default_configuration
from igx.report.claims import CLAIMS
from igx.report.evidence import Gates
from igx.report.pipeline import Query, compare, judge_claims
from igx.report.stats import Bootstrap
from igx.report.verdicts import CONTRADICTED, INCONCLUSIVE, INSUFFICIENT, SUPPORTED, Context, Threshold, decide
from igx.runs.registry import Registry

MINIGRID_FRAMES = [i * 2**17 for i in range(9)]  # 0 .. 2^20, the paper's budget
GRAPH_FRAMES = [i * 2**14 for i in range(9)]  # 0 .. 2^17, the budget taken for Section 4
VIZDOOM_FRAMES = [i * 2**18 for i in range(9)]  # 0 .. 2^21
BOOTSTRAP = Bootstrap(resamples=200)
OTHERS = ("ppo", "teacher_distill", "on_policy_distill", "on_policy_distill_r", "n_distill_r",
          "expert_matching_r", "teacher_distill_ppo")


def frames_for(env: str) -> list[int]:
    if env.startswith("example"):
        return GRAPH_FRAMES
    return VIZDOOM_FRAMES if env.startswith("monster") else MINIGRID_FRAMES


def flat(registry, env, algo, finals, frames=None, **kwargs):
    """One run per value, every evaluation point at that value (so final = AUC = it)."""
    frames = frames or frames_for(env)
    for seed, value in enumerate(finals):
        add_run(registry, env=env, algo=algo, seed=seed, frames=frames, returns=[value] * len(frames), **kwargs)


@pytest.fixture
def registry(igx_home):
    with Registry() as opened:
        yield opened


def judged(registry, query=Query(), gates=None):
    report = judge_claims(registry, query, BOOTSTRAP, gates)
    return {result.id: result for result in report.results}, report


def test_every_claim_is_evaluated_and_no_runs_decide_nothing(registry):
    results, report = judged(registry)
    assert list(results) == ["S1", "S2", "S3", "S4", *(f"M{i}" for i in range(1, 11)), "V1", "V2", "G1", "G2"]
    assert [c.id for c in CLAIMS] == list(results)
    assert all(results[c].verdict == INSUFFICIENT for c in results if c != "G1")
    assert results["G1"].verdict == SUPPORTED  # exact values: no runs needed
    assert results["G2"].verdict == INSUFFICIENT  # the absence of evidence supports nothing
    assert report.to_json()["gates"] == {"min_seeds": 3, "min_frames_fraction": 0.5, "named_groups": False}
    assert "igx run --algo teacher_distill --env example_1 --seeds 3 --frames 131072" in results["S1"].commands


def test_a_thin_registry_gets_insufficient_evidence_and_the_commands_that_fix_it(registry):
    """One seed and one evaluation at 2,048 frames used to make S1, S4, M2, M3 and G2 supported."""
    for env, algo, value in [("example_1", "teacher_distill", 0.98), ("example_1", "on_policy_distill", 0.98),
                             ("example_4", "advisor", 0.1), ("example_4", "elf", 0.98),
                             ("single_branch", "ppo", 0.1), ("single_branch", "elf", 0.9),
                             ("single_branch", "expert_matching_r", 0.1)]:
        flat(registry, env, algo, [value], frames=[2048])
    results, _ = judged(registry)
    assert {c: r.verdict for c, r in results.items() if c != "G1"} == {c: INSUFFICIENT for c in results if c != "G1"}
    s1 = results["S1"].parts[0]
    assert "teacher_distill on example_1: 1 seed, needs at least 3 (--min-seeds)" in s1.reasons
    assert any("evaluated to 2048 frames, needs at least 65536" in reason for reason in s1.reasons)
    assert s1.commands == ["igx run --algo teacher_distill --env example_1 --seeds 3 --frames 131072"]
    assert "igx run --algo ppo --env single_branch --seeds 3 --frames 1048576" in results["M2"].commands


def test_decided_at_the_gates_and_reduced_below_the_full_protocol(registry):
    flat(registry, "example_1", "teacher_distill", [0.98, 0.97, 0.98], return_std=0.02)
    flat(registry, "example_1", "on_policy_distill", [0.97, 0.98, 0.975], return_std=0.02)
    flat(registry, "example_2", "teacher_distill", [0.98, 0.975, 0.97])  # S2 says it falls short
    flat(registry, "single_branch", "expert_matching_r", [0.3, 0.7, 0.45, 0.55])  # straddles 0.5
    results, _ = judged(registry)
    assert results["S1"].verdict_text == SUPPORTED  # 3 seeds x 2^17 is the full Section 4 protocol
    assert results["S2"].verdict == CONTRADICTED
    assert [p.verdict for p in results["S2"].parts] == [CONTRADICTED, INSUFFICIENT]
    assert results["M3"].verdict_text == "inconclusive (reduced: 4 seeds)"
    assert results["M3"].to_json()["verdict"] == "inconclusive (reduced: 4 seeds)"
    assert results["M3"].to_json()["outcome"] == INCONCLUSIVE
    part = results["S1"].parts[0]
    assert part.interval.estimate == pytest.approx(0.9767, abs=1e-4) and part.threshold == pytest.approx(0.93)
    assert part.cells[0]["seeds"] == 3 and part.cells[0]["frames"] == 2**17 and part.cells[0]["frames_fraction"] == 1.0


@pytest.mark.parametrize("seeds, frames, expected", [
    (10, MINIGRID_FRAMES, "supported"),
    (3, MINIGRID_FRAMES, "supported (reduced: 3 seeds)"),
    (3, MINIGRID_FRAMES[:5], "supported (reduced: 3 seeds, 524288 frames)"),
    (3, MINIGRID_FRAMES[:4], "insufficient evidence"),  # 393216 < half of 2^20
    (2, MINIGRID_FRAMES, "insufficient evidence"),
])
def test_the_verdict_says_how_far_below_the_paper_it_was_reached(registry, seeds, frames, expected):
    spread = [0.01 * (i % 3) for i in range(seeds)]
    flat(registry, "late_explore", "elf", [0.9 + s for s in spread], frames=frames, return_std=0.3)
    flat(registry, "late_explore", "advisor", [0.85 + s for s in spread], frames=frames, return_std=0.3)
    for algo in OTHERS:
        flat(registry, "late_explore", algo, [0.1 + s for s in spread], frames=frames, return_std=0.3)
    results, _ = judged(registry)
    assert results["M9"].verdict_text == expected
    assert len(results["M9"].parts) == 14


def test_the_gates_can_be_moved(registry):
    flat(registry, "late_explore", "elf", [0.9, 0.92], frames=MINIGRID_FRAMES[:3])  # 2 seeds, 1/4 budget
    flat(registry, "late_explore", "ppo", [0.1, 0.12], frames=MINIGRID_FRAMES[:3])
    results, _ = judged(registry)
    assert results["M9"].parts[0].verdict == INSUFFICIENT
    results, report = judged(registry, gates=Gates(min_seeds=2, min_frames_fraction=0.25))
    assert results["M9"].parts[0].verdict == SUPPORTED
    assert report.to_json()["gates"]["min_seeds"] == 2


def test_a_tiny_difference_between_noisy_evaluations_is_not_supported(registry):
    """M2 was supported on a difference of 0.0001: equal seeds gave a zero-width interval."""
    flat(registry, "single_branch", "elf", [0.5001] * 10, return_std=0.45)
    flat(registry, "single_branch", "ppo", [0.5] * 10, return_std=0.45)
    results, _ = judged(registry)
    part = results["M2"].parts[0]
    assert part.verdict == INCONCLUSIVE and part.interval.low < 0 < part.interval.high
    assert results["M2"].verdict_text == INCONCLUSIVE  # 10 seeds x 2^20: the full protocol


def test_holm_keeps_24_comparisons_from_deciding_what_one_would(registry):
    """Each ELF-over-rival difference alone has a 95% interval above 0 (p ~ 0.02); over M7's 24
    comparisons Holm leaves them undecided. The same difference alone (M2) is supported."""
    for env in ("early_explore_1", "early_explore_2", "early_explore_3"):
        flat(registry, env, "elf", [0.6, 0.7, 0.8])
        for algo in (*OTHERS, "advisor"):
            flat(registry, env, algo, [0.3, 0.4, 0.5])
    flat(registry, "single_branch", "elf", [0.6, 0.7, 0.8])
    flat(registry, "single_branch", "ppo", [0.3, 0.4, 0.5])
    results, _ = judged(registry)
    m7 = results["M7"]
    assert len(m7.parts) == 24 and all(p.interval.low > 0 for p in m7.parts)
    assert all(p.p_value < 0.05 <= p.p_holm for p in m7.parts)
    assert m7.verdict == INCONCLUSIVE
    assert results["M2"].verdict_text == "supported (reduced: 3 seeds)"
    assert results["M2"].parts[0].p_holm == results["M2"].parts[0].p_value < 0.05


def test_cells_that_cannot_be_compared_make_the_part_insufficient(registry):
    flat(registry, "late_explore", "elf", [0.9, 0.85, 0.88])
    flat(registry, "late_explore", "ppo", [0.1, 0.2, 0.15], frames=[i * 2**16 for i in range(17)])
    flat(registry, "late_explore", "advisor", [0.8, 0.82, 0.79], frames_total=2**20 + 4096)
    results, _ = judged(registry)
    parts = {p.text: p for p in results["M9"].parts}
    over_ppo = parts["ELF final > PPO final on Late Explore"]
    assert over_ppo.verdict == INSUFFICIENT
    assert any("evaluation schedules differ" in reason for reason in over_ppo.reasons)
    assert over_ppo.commands == ["igx run --algo ppo --env late_explore --seeds 3 --frames 1048576"]
    advisor_over_ppo = parts["ADVISOR final > PPO final on Late Explore"]
    assert any("frame budgets differ (1052672 vs 1048576)" in r for r in advisor_over_ppo.reasons)


def test_a_non_default_configuration_needs_its_group_named(registry):
    defaults = Query(defaults=default_configuration)
    flat(registry, "single_branch", "elf", [0.6, 0.7, 0.8], config={"lr": 5e-4}, group="tuned-elf")
    flat(registry, "single_branch", "ppo", [0.3, 0.4, 0.5], config={"lr": 1e-3, "precision": "bf16"})
    results, _ = judged(registry, defaults)
    part = results["M2"].parts[0]
    assert part.verdict == INSUFFICIENT
    assert any("not igx's default configuration (lr=0.0005)" in r for r in part.reasons)
    named, _ = judged(registry, Query(groups=["tuned-elf", "single_branch-ppo"], defaults=default_configuration))
    assert named["M2"].parts[0].verdict == SUPPORTED


def test_the_group_at_the_paper_budget_is_the_one_used(registry):
    flat(registry, "late_explore", "elf", [0.9, 0.9, 0.9], group="paper")
    flat(registry, "late_explore", "elf", [0.2] * 5, frames=MINIGRID_FRAMES[:5], frames_total=2**19, group="short")
    comparison = compare(registry, Query(), BOOTSTRAP)
    assert comparison.primary[("late_explore", "elf")].cell.group == "paper"
    assert any("use group paper" in note and "the paper's frame budget" in note for note in comparison.notes)


def test_threshold_semantics_at_the_edge(registry):
    """'x >= t' needs the interval strictly above t: x = t exactly decides nothing."""
    flat(registry, "open", "elf", [0.75, 0.75, 0.75])
    primary = compare(registry, Query(), BOOTSTRAP).primary
    context = Context(primary, Gates())
    at_least = Threshold("open", "elf", "final_return", ">=", 0.75).evaluate(context)
    below = Threshold("open", "elf", "final_return", "<", 0.75).evaluate(context)
    decide([at_least]), decide([below])
    assert (at_least.verdict, below.verdict) == (INCONCLUSIVE, INCONCLUSIVE)


def test_g2_catches_a_learner_above_the_agent_optimal_value(registry):
    v_star = environments.get_env_info("example_2").v_agent_optimal
    flat(registry, "example_2", "ppo", [v_star + 0.02, v_star + 0.021, v_star + 0.019])
    flat(registry, "example_3", "ppo", [0.5, 0.6, 0.55])
    flat(registry, "example_1", "ppo", [0.5])  # one seed: no verdict either way
    flat(registry, "example_2", "cosil", [1.5] * 3)  # COSIL is in no claim
    results, _ = judged(registry)
    verdicts = {p.text: p.verdict for p in results["G2"].parts}
    assert results["G2"].verdict == CONTRADICTED
    assert verdicts == {"PPO final not above V*_L = 0.9800 on Example I": INSUFFICIENT,
                        "PPO final not above V*_L = 0.9700 on Example II": CONTRADICTED,
                        "PPO final not above V*_L = 0.9700 on Example III": SUPPORTED}


def test_g1_checks_equality_where_the_paper_says_so(registry):
    results, _ = judged(registry)
    texts = [p.text for p in results["G1"].parts]
    assert any(t.startswith("V_E = V*_L on Single Branch") for t in texts)
    assert any(t.startswith("V_E > V*_L on Late Explore") for t in texts)
    assert len(texts) == sum(1 for i in environments.list_envs() if i.v_expert is not None)


def test_vizdoom_claims_use_success_rates(registry):
    for seed in range(3):
        add_run(registry, env="monster_room_2", algo="elf", seed=seed, frames=VIZDOOM_FRAMES,
                returns=[-1.0] * 9, success=[0.9] * 9, episodes=128)
        add_run(registry, env="monster_room_2", algo="ppo", seed=seed, frames=VIZDOOM_FRAMES,
                returns=[1.5] * 9, success=[0.2] * 9, episodes=128)
    results, _ = judged(registry)
    ppo_part = results["V2"].parts[0]
    assert ppo_part.text == "ELF final success > PPO final success on Monster Room 2"
    assert ppo_part.interval.estimate == pytest.approx(0.7)
    assert ppo_part.interval.low < 0.7  # the episodes' binomial noise widens it: p(1-p)/128
    assert ppo_part.verdict == SUPPORTED
