"""Figure 2 as an object: panels, curves, colours, bands, reference lines, "no runs", files, gaps."""

import numpy as np
import pytest
from matplotlib.colors import to_rgba

import environments
from igx.report import grid
from igx.report.bench import add_run
from igx.report.cells import build_cells
from igx.report.figure import build_figure2, curve_of
from igx.report.frame import load_frame
from igx.report.pipeline import Query, figure2
from igx.report.stats import Bootstrap
from igx.runs.registry import Registry

FRAMES = [8192 * (i + 1) for i in range(6)]
BOOTSTRAP = Bootstrap(resamples=200)


@pytest.fixture
def registry(igx_home):
    with Registry() as opened:
        for seed in range(3):
            add_run(opened, env="late_explore", algo="ppo", seed=seed, frames=FRAMES,
                    returns=np.linspace(0.0, 0.3 + 0.1 * seed, 6))
            add_run(opened, env="late_explore", algo="elf", seed=seed, frames=FRAMES,
                    returns=np.linspace(0.0, 0.8, 6))
        add_run(opened, env="open", algo="elf", seed=0, group="open-elf-a", frames=FRAMES, returns=[0.5] * 6)
        add_run(opened, env="open", algo="elf", seed=0, group="open-elf-b", frames=FRAMES, returns=[0.6] * 6)
        yield opened


def curves(ax):
    return [line for line in ax.get_lines() if str(line.get_gid()).startswith("curve:")]


def references(ax):
    return {line.get_label(): line.get_ydata()[0] for line in ax.get_lines()
            if str(line.get_gid()).startswith("reference:")}


def test_panels_curves_colours_and_reference_lines(registry):
    figure = build_figure2(build_cells(load_frame(registry).frame), bootstrap=BOOTSTRAP)
    axes = figure.axes
    titles = [ax.get_title() for ax in axes]
    minigrid = [info.paper_name for info in environments.list_envs() if info.family == "minigrid"]
    assert titles == [*minigrid, "Monster Room 1", "Monster Room 2"]
    late = axes[titles.index("Late Explore")]
    assert [(line.get_label(), to_rgba(line.get_color())) for line in curves(late)] == [
        ("PPO", to_rgba("red")), ("ELF", to_rgba("green"))]
    info = environments.get_env_info("late_explore")
    assert references(late) == {"expert V_E (exact)": pytest.approx(info.v_expert),
                                "agent-optimal upper bound V*_L (full memory)": pytest.approx(info.v_agent_optimal)}
    elf_mean = curves(late)[1].get_ydata()
    assert elf_mean == pytest.approx(np.linspace(0.0, 0.8, 6))
    assert len(late.collections) == 2  # one band per curve


def test_panels_without_runs_say_so_and_vizdoom_draws_the_measured_expert(registry):
    figure = build_figure2(build_cells(load_frame(registry).frame), bootstrap=BOOTSTRAP)
    texts = {ax.get_title(): [t.get_text() for t in ax.texts] for ax in figure.axes}
    assert texts["Single Branch"] == ["no runs"]
    assert texts["Late Explore"] == []
    assert texts["Monster Room 1"] == ["no runs"]
    rooms = [ax for ax in figure.axes if ax.get_title().startswith("Monster Room")]
    assert all(references(ax) == {"expert success rate (measured)": 1.0} for ax in rooms)
    assert all(ax.get_ylabel() == "success rate" for ax in rooms)
    assert len(references(figure.axes[0])) == 2  # a panel without runs still shows V_E and V*_L


def test_several_groups_are_separate_curves_labelled_by_group(registry):
    figure = build_figure2(build_cells(load_frame(registry).frame), bootstrap=BOOTSTRAP)
    open_panel = next(ax for ax in figure.axes if ax.get_title() == "Open")
    assert [line.get_label() for line in curves(open_panel)] == ["ELF [group open-elf-a]", "ELF [group open-elf-b]"]
    legend = figure.legends[0]
    labels = [text.get_text() for text in legend.get_texts()]
    assert labels[:2] == ["PPO", "ELF"] and "ELF [group open-elf-a]" in labels
    assert labels[-3:] == ["expert V_E (exact)", "agent-optimal upper bound V*_L (full memory)",
                           "expert success rate (measured)"]


def test_std_band_is_the_population_std_and_ci_band_contains_the_mean(registry):
    cell = next(c for c in build_cells(load_frame(registry).frame) if c.algo == "ppo")
    std = curve_of(cell, "std", BOOTSTRAP, "PPO")
    spread = cell.returns.std(axis=0)  # ddof 0
    assert std.high - std.mean == pytest.approx(spread) and std.mean - std.low == pytest.approx(spread)
    ci = curve_of(cell, "ci", BOOTSTRAP, "PPO")
    assert np.all(ci.low <= ci.mean + 1e-12) and np.all(ci.mean <= ci.high + 1e-12)
    assert ci.high[-1] - ci.low[-1] > 0 and ci.high[0] == ci.low[0] == 0.0


def test_figure2_saves_png_and_pdf_and_lists_the_gaps(registry, igx_home):
    result = figure2(registry, Query(), band="ci", bootstrap=BOOTSTRAP, out=None, home=igx_home)
    assert result.paths == [igx_home / "figures" / "figure2.png", igx_home / "figures" / "figure2.pdf"]
    assert result.paths[0].read_bytes()[:4] == b"\x89PNG" and result.paths[1].read_bytes()[:4] == b"%PDF"
    assert "igx run --algo ppo --env single_branch --seeds 10" in result.commands
    assert "igx run --algo elf --env late_explore --seeds 10" not in result.commands
    assert "igx run --algo teacher_distill --env late_explore --seeds 10" in result.commands
    assert len(result.commands) == 10 * 9 - 3  # late_explore x {ppo, elf} and open x elf are there
    assert "igx run --algo elf --env monster_room_1 --seeds 3" in result.commands  # ViZDoom: the paper's 3 seeds
    assert not any("not built yet" in n for n in result.notes)


def test_env_filter_draws_those_panels_and_out_takes_a_stem(registry, tmp_path):
    result = figure2(registry, Query(envs=["example_1", "late_explore"]), band="std", bootstrap=BOOTSTRAP,
                     out=tmp_path / "mine.pdf", home=tmp_path)
    assert [ax.get_title() for ax in result.figure.axes if ax.get_visible() and ax.axison] == [
        "Late Explore", grid.env_panel("example_1").paper_name]
    assert [p.name for p in result.paths] == ["mine.png", "mine.pdf"] and all(p.exists() for p in result.paths)
