"""Seeds beyond 0..N-1: `--seeds A..B` (inclusive) and `--seed S`, while `--seeds N` keeps meaning
0..N-1; a single seed reads "seed 7"; a bad range is one line, exit 2, nothing queued."""

import pytest

from clitools import igx, igx_json
from igx.cli.seeds import MAX_SEED, Seeds, parse_seeds
from igx.errors import ConfigError

TINY = ("run", "--algo", "ppo", "--env", "example_1", "--frames", "2048", "--eval-every", "2048",
        "--eval-episodes", "8", "--jobs", "1")


def seeds_of_the_group() -> list[int]:
    runs = igx_json("ls", "--json", "--all")
    assert len({r["group"] for r in runs}) == 1
    return sorted(r["seed"] for r in runs)


def test_ranges_single_seeds_and_counts_add_to_one_group(igx_home, monkeypatch):
    ranged = igx(*TINY, "--seeds", "3..4")
    assert ranged.exit_code == 0, ranged.output
    assert "seeds 3..4," in ranged.stderr
    assert seeds_of_the_group() == [3, 4]
    assert all(r["status"] == "finished" for r in igx_json("ls", "--json"))

    started = []  # from here on, what each command would train, instead of training it
    monkeypatch.setattr("igx.cli.run.execute", lambda registry, run_ids, *a, **k: started.append(run_ids) or 0)
    single = igx(*TINY, "--seed", "7")
    assert single.exit_code == 0, single.output
    assert "seed 7," in single.stderr and "7..7" not in single.stderr
    assert seeds_of_the_group() == [3, 4, 7]

    counted = igx(*TINY, "--seeds", "2")  # a count still means 0..N-1
    assert counted.exit_code == 0, counted.output
    assert "seeds 0..1," in counted.stderr
    assert seeds_of_the_group() == [0, 1, 3, 4, 7]

    again = igx(*TINY, "--seeds", "4..5")  # a finished seed is skipped, as with a count
    assert again.exit_code == 0, again.output
    assert again.stderr.count("already finished: skipped") == 1
    by_seed = {r["seed"]: r["id"] for r in igx_json("ls", "--json")}
    assert started[-1] == [by_seed[5]]
    assert seeds_of_the_group() == [0, 1, 3, 4, 5, 7]


def test_the_default_is_seed_0_and_reads_as_one_seed(igx_home, monkeypatch):
    queued = []
    monkeypatch.setattr("igx.cli.run.execute", lambda registry, run_ids, *a, **k: queued.append(run_ids) or 0)
    result = igx(*TINY)
    assert result.exit_code == 0, result.output
    assert "seed 0," in result.stderr and "seeds 0..0" not in result.stderr
    assert [r["seed"] for r in igx_json("ls", "--json")] == [0] and len(queued[0]) == 1


@pytest.mark.parametrize("args, fragment", [
    (("--seeds", "5..2"), "--seeds 5..2 is empty: a range A..B needs A <= B"),
    (("--seeds", "a..b"), "--seeds takes a count N (seeds 0..N-1) or an inclusive range A..B"),
    (("--seeds", "3..x"), "--seeds takes a count N"),
    (("--seeds", "1.5"), "--seeds takes a count N"),
    (("--seeds", "0"), "--seeds must be at least 1 (valid: 1..10000), got 0"),
    (("--seeds", "-2"), "--seeds must be at least 1"),
    (("--seeds", "10001"), "--seeds must be at most 10000 (valid: 1..10000)"),
    (("--seeds", "0..10000"), "--seeds 0..10000 names 10001 seeds; at most 10000 at once"),
    (("--seeds", "-1..3"), f"--seeds: a seed must lie in 0..{MAX_SEED}, got -1..3 (seed -1)"),
    (("--seeds", f"{MAX_SEED}..{MAX_SEED + 1}"), "a seed must lie in 0.."),
    (("--seed", "-1"), f"--seed: a seed must lie in 0..{MAX_SEED}, got -1"),
    (("--seed", str(MAX_SEED + 1)), "--seed: a seed must lie in"),
    (("--seeds", "3", "--seed", "1"), "--seed and --seeds both choose the seeds"),
])
def test_bad_seeds_are_one_line_exit_2_and_nothing_is_queued(igx_home, args, fragment):
    result = igx(*TINY, *args)
    errors = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
    assert result.exit_code == 2, result.output
    assert len(errors) == 1 and fragment in errors[0], result.stderr
    assert "Traceback" not in result.output
    assert not (igx_home / "registry.db").exists()


def test_parse_seeds_forms():
    assert parse_seeds(None, None) == Seeds(0, 0)
    assert list(parse_seeds("10", None).values()) == list(range(10))
    assert list(parse_seeds(" 3 .. 9 ", None).values()) == list(range(3, 10))
    assert parse_seeds("4..4", None).describe() == "seed 4"
    assert parse_seeds(None, 0) == Seeds(0, 0)  # --seed 0 is given, not "no seed"
    assert parse_seeds(3, None, seeds_name="seeds", where=" in s.toml").describe() == "seeds 0..2"
    with pytest.raises(ConfigError, match=r"^seeds 9\.\.1 in s\.toml is empty"):
        parse_seeds("9..1", None, seeds_name="seeds", where=" in s.toml")
