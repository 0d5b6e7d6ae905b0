"""Registry (filled through its public API) -> tidy frame -> aligned cells, and their notes."""

import numpy as np
import pytest

from igx.bench.registry_fill import add_run
from igx.report.cells import ScheduleMismatch, build_cells, primary_cells, protocol_notes, selection_notes
from igx.report.frame import COLUMNS, load_frame
from igx.runs.registry import Registry

FRAMES = [2048, 4096, 6144, 8192]


@pytest.fixture
def registry(igx_home):
    with Registry() as opened:
        yield opened


def test_frame_has_the_tidy_columns_and_counts_finished_runs_only(registry):
    add_run(registry, env="late_explore", algo="ppo", seed=0, frames=FRAMES, returns=[0.1, 0.2, 0.3, 0.4],
            success=[0.0, 0.5, 0.5, 1.0])
    add_run(registry, env="late_explore", algo="ppo", seed=1, frames=FRAMES[:2], returns=[0.1, 0.2], status="running")
    add_run(registry, env="late_explore", algo="ppo", seed=2, frames=[], returns=[], status="queued")
    selection = load_frame(registry)
    frame = selection.frame
    assert set(COLUMNS) <= set(frame.columns)
    assert list(frame["frames"]) == FRAMES and set(frame["status"]) == {"finished"}
    assert list(frame["success_rate"]) == [0.0, 0.5, 0.5, 1.0] and set(frame["episodes"]) == {512}
    assert selection.left_out == {"queued": 1, "running": 1}
    assert any("--include-running" in note for note in selection_notes(selection))
    with_running = load_frame(registry, include_running=True).frame
    assert sorted(set(with_running["seed"])) == [0, 1]


def test_filters_and_frames_at(registry):
    add_run(registry, env="late_explore", algo="ppo", seed=0, frames=FRAMES, returns=[0.1] * 4)
    add_run(registry, env="open", algo="ppo", seed=0, frames=FRAMES, returns=[0.2] * 4)
    add_run(registry, env="open", algo="elf", seed=0, frames=FRAMES, returns=[0.3] * 4)
    assert set(load_frame(registry, envs=["open"]).frame["algo"]) == {"ppo", "elf"}
    assert set(load_frame(registry, envs=["open", "late_explore"], algos=["ppo"]).frame["env"]) == {"open", "late_explore"}
    cut = load_frame(registry, frames_at=4096)
    assert cut.frame["frames"].max() == 4096
    assert any("frames <= 4096" in note for note in selection_notes(cut))


def test_seeds_are_cut_to_the_shortest_common_schedule_with_a_note(registry):
    add_run(registry, env="open", algo="ppo", seed=0, frames=FRAMES, returns=[0.1, 0.2, 0.3, 0.4])
    short = add_run(registry, env="open", algo="ppo", seed=1, frames=FRAMES[:3], returns=[0.3, 0.4, 0.5],
                    status="interrupted")
    cells = build_cells(load_frame(registry, include_running=True).frame)
    assert len(cells) == 1
    cell = cells[0]
    assert list(cell.frames) == FRAMES[:3] and cell.seeds == (0, 1)
    assert np.allclose(cell.returns, [[0.1, 0.2, 0.3], [0.3, 0.4, 0.5]])
    assert "cut to the shortest common schedule" in cell.notes[0] and short.id in cell.notes[0]
    assert cell.final_returns() == pytest.approx([0.3, 0.5])


def test_runs_evaluated_at_different_frames_are_refused(registry):
    add_run(registry, env="open", algo="ppo", seed=0, frames=FRAMES, returns=[0.1] * 4)
    add_run(registry, env="open", algo="ppo", seed=1, frames=[1000, 4096, 6144, 8192], returns=[0.1] * 4)
    with pytest.raises(ScheduleMismatch, match="different frames"):
        build_cells(load_frame(registry).frame)


def test_groups_stay_apart_and_the_fullest_one_is_primary(registry):
    for seed in range(3):
        add_run(registry, env="open", algo="elf", seed=seed, group="g-many", frames=FRAMES, returns=[0.5] * 4)
    add_run(registry, env="open", algo="elf", seed=0, group="g-one", frames=FRAMES, returns=[0.9] * 4)
    cells = build_cells(load_frame(registry).frame)
    assert [(c.group, c.n_seeds) for c in cells] == [("g-many", 3), ("g-one", 1)]
    chosen, notes = primary_cells(cells)
    assert chosen[("open", "elf")].group == "g-many"
    assert "2 configuration groups" in notes[0] and "--group" in notes[0]
    assert [c.group for c in build_cells(load_frame(registry, groups=["g-one"]).frame)] == ["g-one"]


def test_protocol_notes_say_shorter_and_fewer_than_the_paper(registry):
    add_run(registry, env="open", algo="ppo", seed=0, frames=FRAMES, returns=[0.5] * 4)
    for seed in range(3):  # the Section 4 examples: 3 seeds x 2^17 is the protocol taken as the paper's
        add_run(registry, env="example_1", algo="ppo", seed=seed, frames=[2**16, 2**17], returns=[0.5] * 2)
    add_run(registry, env="example_2", algo="ppo", seed=0, frames=FRAMES, returns=[0.5] * 4)
    notes = protocol_notes(build_cells(load_frame(registry).frame))
    assert len(notes) == 2
    assert "shorter than the paper's" in notes[0] and "8192 frames: open x ppo, example_2 x ppo" in notes[0]
    assert "fewer seeds" in notes[1] and "1 seed: open x ppo, example_2 x ppo" in notes[1]
    assert "example_1" not in " ".join(notes)  # at its full protocol


def test_a_cell_carries_its_configuration_and_evaluation_noise(registry):
    add_run(registry, env="open", algo="ppo", seed=0, frames=FRAMES, returns=[0.5] * 4, return_std=0.4,
            episodes=100, config={"lr": 5e-4}, frames_total=9000)
    cell = build_cells(*(lambda s: (s.frame, s.configs))(load_frame(registry)))[0]
    assert cell.config == {"algo": "ppo", "env": "open", "lr": 5e-4} and cell.frames_total == 9000
    assert cell.episode_counts() == (100,)
    # final = the last of 4 points: var 0.4^2 / 100; AUC averages 4 points: (0.16 / 100) / 4
    assert cell.noise_var("final_return") == pytest.approx([0.0016])
    assert cell.noise_var("auc") == pytest.approx([0.0004])
    assert cell.noise_var("final_success") == pytest.approx([0.25 / 100])
