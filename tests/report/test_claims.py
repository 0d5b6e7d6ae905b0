"""The claim evaluator on constructed registries: each verdict, the threshold semantics, G1, G2."""

import pytest

import environments
from igx.report.bench import add_run
from igx.report.claims import CLAIMS
from igx.report.pipeline import Query, compare, judge_claims
from igx.report.stats import Bootstrap
from igx.report.verdicts import CONTRADICTED, INCONCLUSIVE, NO_DATA, SUPPORTED, Threshold
from igx.runs.registry import Registry

FRAMES = [2048 * (i + 1) for i in range(10)]
BOOTSTRAP = Bootstrap(resamples=500)


def flat(registry, env, algo, finals, group=None):
    """One run per value: ten evaluation points all at that value (so final = AUC = it)."""
    for seed, value in enumerate(finals):
        add_run(registry, env=env, algo=algo, seed=seed, frames=FRAMES, returns=[value] * len(FRAMES),
                group=group)


@pytest.fixture
def registry(igx_home):
    with Registry() as opened:
        yield opened


def judged(registry):
    report = judge_claims(registry, Query(), BOOTSTRAP)
    return {result.id: result for result in report.results}, report


def test_every_claim_of_paper_claims_md_is_evaluated(registry):
    results, report = judged(registry)
    assert list(results) == ["S1", "S2", "S3", "S4", *(f"M{i}" for i in range(1, 11)), "V1", "V2", "G1", "G2"]
    assert [c.id for c in CLAIMS] == list(results)
    assert all(results[c].verdict == NO_DATA for c in results if c != "G1")
    assert results["G1"].verdict == SUPPORTED  # exact values: no runs needed
    assert report.to_json()["bootstrap"]["resamples"] == 500


def test_supported_contradicted_inconclusive_and_no_data(registry):
    flat(registry, "example_1", "teacher_distill", [0.98, 0.98, 0.98])
    flat(registry, "example_1", "on_policy_distill", [0.97, 0.98, 0.96])
    flat(registry, "example_2", "teacher_distill", [0.98, 0.97, 0.98])  # S2 says it falls short
    flat(registry, "single_branch", "expert_matching_r", [0.3, 0.7, 0.45, 0.55])  # straddles 0.5
    results, _ = judged(registry)
    assert results["S1"].verdict == SUPPORTED
    assert results["S2"].verdict == CONTRADICTED
    assert [p.verdict for p in results["S2"].parts] == [CONTRADICTED, NO_DATA]
    assert results["M3"].verdict == INCONCLUSIVE
    assert results["S4"].verdict == NO_DATA
    part = results["S1"].parts[0]
    assert part.interval.estimate == pytest.approx(0.98) and part.threshold == pytest.approx(0.93)
    assert part.cells[0]["seeds"] == 3 and part.cells[0]["frames"] == FRAMES[-1]
    assert any("fewer seeds" in w for w in results["M3"].warnings)
    assert any("shorter than the paper's" in w for w in results["M3"].warnings)
    assert results["S1"].warnings == []  # graph examples have no paper protocol


def test_orderings_use_the_difference_of_bootstrap_means(registry):
    flat(registry, "late_explore", "elf", [0.9, 0.85, 0.88])
    flat(registry, "late_explore", "advisor", [0.8, 0.82, 0.79])
    for algo in ("ppo", "teacher_distill", "on_policy_distill", "on_policy_distill_r", "n_distill_r",
                 "expert_matching_r", "teacher_distill_ppo"):
        flat(registry, "late_explore", algo, [0.1, 0.2, 0.15])
    results, _ = judged(registry)
    assert results["M9"].verdict == SUPPORTED and len(results["M9"].parts) == 14
    elf_over_ppo = results["M9"].parts[0]
    assert elf_over_ppo.text == "ELF final > PPO final on Late Explore"
    assert elf_over_ppo.interval.estimate == pytest.approx(0.8767 - 0.15, abs=1e-3)
    assert elf_over_ppo.interval.low > 0


def test_partly_missing_claims_are_inconclusive(registry):
    flat(registry, "backtrack_1", "elf", [0.9, 0.9])
    results, _ = judged(registry)
    assert [p.verdict for p in results["M6"].parts].count(SUPPORTED) == 1
    assert results["M6"].verdict == INCONCLUSIVE


def test_threshold_semantics_at_the_edge(registry):
    flat(registry, "open", "elf", [0.75, 0.75])
    primary = compare(registry, Query(), BOOTSTRAP).primary
    at_least = Threshold("open", "elf", "final_return", ">=", 0.75).evaluate(primary, BOOTSTRAP)
    below = Threshold("open", "elf", "final_return", "<", 0.75).evaluate(primary, BOOTSTRAP)
    assert (at_least.verdict, below.verdict) == (SUPPORTED, CONTRADICTED)  # x = t exactly satisfies x >= t


def test_g2_catches_a_learner_above_the_agent_optimal_value(registry):
    v_star = environments.get_env_info("example_2").v_agent_optimal
    flat(registry, "example_2", "ppo", [v_star + 0.02] * 3)
    flat(registry, "example_3", "ppo", [0.5, 0.6])
    flat(registry, "example_2", "cosil", [1.5])  # COSIL is in no claim
    results, _ = judged(registry)
    verdicts = {p.text: p.verdict for p in results["G2"].parts}
    assert results["G2"].verdict == CONTRADICTED
    assert verdicts == {"PPO final not above V*_L = 0.9700 on Example II": CONTRADICTED,
                        "PPO final not above V*_L = 0.9700 on Example III": SUPPORTED}


def test_g1_checks_equality_where_the_paper_says_so(registry):
    results, _ = judged(registry)
    texts = [p.text for p in results["G1"].parts]
    assert any(t.startswith("V_E = V*_L on Single Branch") for t in texts)
    assert any(t.startswith("V_E > V*_L on Late Explore") for t in texts)
    assert len(texts) == sum(1 for i in environments.list_envs() if i.v_expert is not None)


def test_vizdoom_claims_use_success_rates(registry):
    for seed in range(3):
        add_run(registry, env="monster_room_2", algo="elf", seed=seed, frames=FRAMES,
                returns=[-1.0] * 10, success=[0.9] * 10)
        add_run(registry, env="monster_room_2", algo="ppo", seed=seed, frames=FRAMES,
                returns=[1.5] * 10, success=[0.2] * 10)
    results, _ = judged(registry)
    ppo_part = results["V2"].parts[0]
    assert ppo_part.text == "ELF final success > PPO final success on Monster Room 2"
    assert ppo_part.verdict == SUPPORTED and ppo_part.interval.estimate == pytest.approx(0.7)
