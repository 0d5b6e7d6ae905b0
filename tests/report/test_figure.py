"""Figure 2 as an object: panels, curves, colours, bands, reference lines, "no runs", files, gaps,
and what makes it a paper's figure: room below 0, markers, shared x ranges, the evidence it rests
on, mathtext labels, styles that read in greyscale, panels of one size. All read from the artists."""

import itertools
from datetime import datetime

import numpy as np
import pytest
from matplotlib.colors import to_rgb, to_rgba

import environments
from igx.bench.registry_fill import add_run
from igx.report import grid
from igx.report.cells import Cell, build_cells
from igx.report.figure import build_figure2
from igx.report.figure_data import curve_of
from igx.report.frame import load_frame
from igx.report.intervals import mean_estimate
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


def texts_with_gid(ax, prefix):
    return [text.get_text() for text in ax.texts if str(text.get_gid()).startswith(prefix)]


def panel(figure, title):
    return next(ax for ax in figure.axes if ax.get_title() == title)


def drawn_panels(figure):
    return [ax for ax in figure.axes if ax.axison]


def figure_of(registry, **kwargs):
    return build_figure2(build_cells(load_frame(registry).frame), bootstrap=BOOTSTRAP, **kwargs)


V_E, V_STAR_L = "expert $V_E$ (exact)", "agent-optimal upper bound $V^*_L$ (full memory)"


def test_panels_curves_colours_and_reference_lines(registry):
    figure = build_figure2(build_cells(load_frame(registry).frame), bootstrap=BOOTSTRAP)
    axes = figure.axes
    titles = [ax.get_title() for ax in axes]
    minigrid = [info.paper_name for info in environments.list_envs() if info.family == "minigrid"]
    assert titles == [*minigrid, "Monster Room 1", "Monster Room 2"]
    late = axes[titles.index("Late Explore")]
    assert [(line.get_label(), to_rgba(line.get_color())) for line in curves(late)] == [
        ("PPO", to_rgba(grid.algorithm_style("ppo").color)), ("ELF", to_rgba(grid.algorithm_style("elf").color))]
    info = environments.get_env_info("late_explore")
    assert references(late) == {V_E: pytest.approx(info.v_expert), V_STAR_L: pytest.approx(info.v_agent_optimal)}
    elf_mean = curves(late)[1].get_ydata()
    assert elf_mean == pytest.approx(np.linspace(0.0, 0.8, 6))
    assert len(late.collections) == 2  # one band per curve


def test_panels_without_runs_say_so_and_vizdoom_draws_the_measured_expert(registry):
    figure = build_figure2(build_cells(load_frame(registry).frame), bootstrap=BOOTSTRAP)
    texts = {ax.get_title(): texts_with_gid(ax, "no-runs") for ax in figure.axes}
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
    assert labels[-3:] == [V_E, V_STAR_L, "expert success rate (measured)"]


def test_std_band_is_the_population_std_and_ci_band_contains_the_mean(registry):
    cell = next(c for c in build_cells(load_frame(registry).frame) if c.algo == "ppo")
    std = curve_of(cell, "std", BOOTSTRAP, "PPO")
    spread = cell.returns.std(axis=0)  # ddof 0
    assert std.high - std.mean == pytest.approx(spread) and std.mean - std.low == pytest.approx(spread)
    ci = curve_of(cell, "ci", BOOTSTRAP, "PPO")
    assert np.all(ci.low <= ci.mean + 1e-12) and np.all(ci.mean <= ci.high + 1e-12)
    assert ci.high[-1] - ci.low[-1] > 0 and ci.high[0] == ci.low[0] == 0.0


def test_ci_band_is_the_cells_own_interval_at_every_point(igx_home):
    """The band at a point is the interval `igx compare` gives the mean over seeds there (the same
    t interval, floored by the episodes' noise), not a bootstrap of 3 seeds' range."""
    with Registry() as registry:
        for seed, top in enumerate([0.2, 0.4, 0.9]):
            add_run(registry, env="late_explore", algo="ppo", seed=seed, frames=FRAMES[:2], returns=[0.1, top],
                    return_std=0.3, episodes=64)
        add_run(registry, env="open", algo="ppo", seed=0, frames=FRAMES[:2], returns=[0.1, 0.5])
        selection = load_frame(registry)
    cells = build_cells(selection.frame, selection.configs)
    curve = curve_of(next(c for c in cells if c.env == "late_explore"), "ci", BOOTSTRAP, "PPO")
    expected = mean_estimate(np.array([0.2, 0.4, 0.9]), np.full(3, 0.3 ** 2 / 64)).bounds(0.95)
    assert (curve.low[1], curve.high[1]) == pytest.approx(expected)
    first = mean_estimate(np.full(3, 0.1), np.full(3, 0.3 ** 2 / 64)).bounds(0.95)  # seeds agree: noise floor
    assert (curve.low[0], curve.high[0]) == pytest.approx(first) and curve.high[0] > curve.low[0]
    one_seed = curve_of(next(c for c in cells if c.env == "open"), "ci", BOOTSTRAP, "PPO")
    assert np.array_equal(one_seed.low, one_seed.mean) and np.array_equal(one_seed.high, one_seed.mean)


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


# --- a paper's figure: what a reader needs to see, checked on the artists -------------------------


def synthetic_cell(env, algo, seeds, frames, value=0.5):
    """A cell as `build_cells` makes it, without a registry: `seeds` runs at `value` throughout."""
    frames = np.asarray(frames, dtype=np.int64)
    returns = np.full((seeds, len(frames)), float(value))
    return Cell(env, algo, f"{env}-{algo}", tuple(f"run-{i}" for i in range(seeds)), tuple(range(seeds)),
                ("finished",) * seeds, frames, returns, returns, datetime(2024, 1, 1))


def test_curves_at_zero_and_single_points_stay_visible(registry):
    for seed in range(3):
        add_run(registry, env="late_explore", algo="advisor", seed=seed, frames=FRAMES, returns=[0.0] * 6)
    add_run(registry, env="backtrack_1", algo="ppo", seed=0, frames=[16384], returns=[0.2])
    figure = figure_of(registry)
    assert all(ax.get_ylim()[0] <= -0.05 for ax in drawn_panels(figure))  # room below 0 everywhere
    flat = next(line for line in curves(panel(figure, "Late Explore")) if line.get_label() == "ADVISOR")
    assert np.all(flat.get_ydata() == 0.0) and flat.get_marker() == grid.algorithm_style("advisor").marker
    single, = curves(panel(figure, "Backtrack 1"))
    assert len(single.get_xdata()) == 1 and single.get_marker() not in ("None", "", None)
    assert single.get_markevery() == (0, 1)  # its one point is marked
    for ax in drawn_panels(figure):
        bands = [c for c in ax.collections if str(c.get_gid()).startswith("band:")]
        assert len(bands) == len(curves(ax))
        assert all(line.get_zorder() > band.get_zorder() for line in curves(ax) for band in bands)
        assert all(line.get_zorder() > ref.get_zorder() for line in curves(ax)
                   for ref in ax.get_lines() if str(ref.get_gid()).startswith("reference:"))


def test_a_long_curve_carries_a_few_staggered_markers():
    cells = [synthetic_cell("open", algo, 3, [8192 * (i + 1) for i in range(128)]) for algo in ("ppo", "elf")]
    lines = curves(panel(build_figure2(cells, bootstrap=BOOTSTRAP), "Open"))
    assert [line.get_markevery() for line in lines] == [(0, 16), (1, 16)]
    assert [line.get_marker() for line in lines] == [grid.algorithm_style(a).marker for a in ("ppo", "elf")]


def test_panels_of_a_family_share_one_x_range(registry):
    add_run(registry, env="backtrack_1", algo="ppo", seed=0, frames=[2**19, 2**20], returns=[0.2, 0.4])
    add_run(registry, env="backtrack_1", algo="elf", seed=0, frames=[16384], returns=[0.2])
    figure = figure_of(registry)
    minigrid = {info.paper_name for info in environments.list_envs() if info.family == "minigrid"}
    assert {panel(figure, title).get_xlim() for title in minigrid} == {(0, 2**20)}  # Open's runs: 48k
    assert {panel(figure, f"Monster Room {i}").get_xlim() for i in (1, 2)} == {(0, 2**21)}
    # runs shorter than the paper's everywhere still span the paper's budget; a longer one widens all
    add_run(registry, env="single_branch", algo="ppo", seed=0, frames=[2**20, 2**21], returns=[0.2, 0.4])
    assert {panel(figure_of(registry), title).get_xlim() for title in minigrid} == {(0, 2**21)}


def test_graph_panels_share_their_longest_run_or_the_protocol_taken_for_them(registry):
    panels = [grid.env_panel(env) for env in ("example_1", "example_2")]
    add_run(registry, env="example_1", algo="ppo", seed=0, frames=[16384, 32768], returns=[0.5, 0.9])
    figure = figure_of(registry, panels=panels)
    assert {ax.get_xlim() for ax in drawn_panels(figure)} == {(0, 2**17)}  # 3 seeds x 2^17 taken as theirs
    title = figure.get_suptitle().replace("\n", " ")
    assert "reduced protocol: 1 seed x 32k frames of the 3 x 128k taken for the Section 4 examples" in title
    add_run(registry, env="example_2", algo="ppo", seed=0, frames=[2**17, 2**18], returns=[0.5, 0.9])
    assert {ax.get_xlim() for ax in drawn_panels(figure_of(registry, panels=panels))} == {(0, 2**18)}


def test_each_panel_states_its_evidence_and_the_title_says_reduced_protocol(registry):
    add_run(registry, env="backtrack_1", algo="ppo", seed=0, frames=[2**19, 2**20], returns=[0.2, 0.4])
    add_run(registry, env="backtrack_1", algo="elf", seed=0, frames=[16384], returns=[0.2])
    add_run(registry, env="backtrack_1", algo="elf", seed=1, frames=[16384], returns=[0.3])
    figure = figure_of(registry)
    assert texts_with_gid(panel(figure, "Late Explore"), "evidence:") == ["3 seeds x 48k frames"]
    assert texts_with_gid(panel(figure, "Backtrack 1"), "evidence:") == ["1-2 seeds, 16k-1M frames"]
    assert texts_with_gid(panel(figure, "Open"), "evidence:") == ["1 seed x 48k frames"]
    assert texts_with_gid(panel(figure, "Single Branch"), "evidence:") == []  # it says "no runs"
    title = figure.get_suptitle().replace("\n", " ")
    assert "reduced protocol: 1-3 seeds, 16k-1M frames of the paper's 10 x 1M on Minigrid" in title


def test_the_full_protocol_is_not_called_reduced():
    maps = [p.id for p in grid.figure2_panels() if p.family == grid.MINIGRID]
    cells = [synthetic_cell(env, algo, 10, [2**19, 2**20]) for env in maps for algo in ("ppo", "elf")]
    figure = build_figure2(cells, bootstrap=BOOTSTRAP)
    assert "reduced protocol" not in figure.get_suptitle()
    minigrid = [ax for ax in figure.axes if not ax.get_title().startswith("Monster Room")]
    assert [texts_with_gid(ax, "evidence:") for ax in minigrid] == [["10 seeds x 1M frames"]] * len(maps)
    thinner = [*cells[:-1], synthetic_cell(maps[-1], "elf", 9, [2**19, 2**20])]  # one seed short
    title = build_figure2(thinner, bootstrap=BOOTSTRAP).get_suptitle().replace("\n", " ")
    assert "reduced protocol: 9-10 seeds x 1M frames of the paper's 10 x 1M on Minigrid" in title


def test_reference_labels_are_mathtext(registry):
    figure = figure_of(registry)
    assert set(references(panel(figure, "Late Explore"))) == {V_E, V_STAR_L}
    legend = [text.get_text() for text in figure.legends[0].get_texts()]
    assert V_E in legend and V_STAR_L in legend


def luminance(color):
    red, green, blue = to_rgb(color)
    return 0.299 * red + 0.587 * green + 0.114 * blue


STYLES = [*grid.FIGURE2_ALGORITHMS, *grid.EXTRA_ALGORITHMS]


def test_every_algorithm_has_its_own_style_and_reads_in_greyscale():
    assert len(STYLES) == 11  # the nine of Figure 2 and two extras
    assert len({(to_rgb(s.color), str(s.linestyle), s.marker) for s in STYLES}) == len(STYLES)
    for a, b in itertools.combinations(STYLES, 2):
        same_grey = abs(luminance(a.color) - luminance(b.color)) <= 0.08
        assert not (same_grey and a.linestyle == b.linestyle and a.marker == b.marker), (a.id, b.id)
        # stricter, as grid's docstring says: near-equal greys never share a line style either,
        # so curves read apart in greyscale even between markers
        assert not (same_grey and a.linestyle == b.linestyle), (a.id, b.id)
    by_id = {s.id: s for s in STYLES}
    for a, b in [("on_policy_distill", "teacher_distill_ppo"), ("n_distill_r", "expert_matching_r")]:
        assert by_id[a].linestyle != by_id[b].linestyle or by_id[a].marker != by_id[b].marker, (a, b)


def test_groups_of_one_algorithm_differ_in_line_style_and_the_legend_shows_markers(registry):
    figure = figure_of(registry)
    first, second = curves(panel(figure, "Open"))
    elf = grid.algorithm_style("elf")
    assert first.get_marker() == second.get_marker() == elf.marker
    assert first.get_linestyle() != second.get_linestyle()
    legend = figure.legends[0]
    entries = dict(zip([t.get_text() for t in legend.get_texts()], legend.legend_handles))
    ppo = grid.algorithm_style("ppo")
    assert entries["PPO"].get_marker() == ppo.marker
    assert entries["PPO"].get_linestyle() == curves(panel(figure, "Late Explore"))[0].get_linestyle()
    assert entries["ELF [group open-elf-b]"].get_marker() == elf.marker


def test_legend_lists_algorithms_in_the_grid_order_whichever_panel_shows_them_first():
    cells = [synthetic_cell("backtrack_1", "elf", 3, FRAMES), synthetic_cell("late_explore", "ppo", 3, FRAMES),
             synthetic_cell("late_explore", "advisor", 3, FRAMES)]
    legend = build_figure2(cells, bootstrap=BOOTSTRAP).legends[0]
    assert [text.get_text() for text in legend.get_texts()][:3] == ["PPO", "ADVISOR", "ELF"]


@pytest.mark.parametrize("envs", [["late_explore"], ["late_explore", "example_1"],
                                  ["single_branch", "backtrack_1", "open"]])
def test_a_figure_of_few_panels_is_sized_to_them(registry, envs):
    full = figure_of(registry)
    panel_width = full.axes[0].get_position().width * full.get_figwidth()
    figure = figure_of(registry, panels=[grid.env_panel(env) for env in envs])
    axes = drawn_panels(figure)
    widths = [ax.get_position().width * figure.get_figwidth() for ax in axes]
    assert widths == [pytest.approx(panel_width, rel=0.02)] * len(envs)  # the full figure's panel size
    assert figure.get_figwidth() < len(envs) * panel_width + (len(envs) - 1) * 0.9 + 1.2
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    title = next(text for text in figure.texts if text.get_gid() == "figure-title")
    legend, title_box = figure.legends[0].get_window_extent(renderer), title.get_window_extent(renderer)
    for box in (legend, title_box):  # on the canvas
        assert box.x0 >= 0 and box.x1 <= figure.bbox.width and box.y0 >= 0 and box.y1 <= figure.bbox.height
    # and clear of the panels: their tick labels, axis labels, titles and evidence lines
    assert legend.y1 <= min(ax.get_tightbbox(renderer).y0 for ax in axes)
    assert title_box.y0 >= max(ax.get_tightbbox(renderer).y1 for ax in axes)
    for evidence in [t for ax in axes for t in ax.texts if str(t.get_gid()).startswith("evidence:")]:
        assert evidence.get_window_extent(renderer).y1 <= evidence.axes.title.get_window_extent(renderer).y0 + 1


def test_the_title_names_what_the_panels_show(registry):
    def title(figure):  # one line however the title wrapped
        return " ".join(figure._suptitle.get_text().split())

    assert "mean evaluation return (ViZDoom: success rate) against training frames" in title(figure_of(registry))
    rooms = build_figure2([], bootstrap=BOOTSTRAP, panels=[grid.env_panel("monster_room_1")])
    assert title(rooms).startswith("Figure 2: success rate against training frames")
    maps = build_figure2([], bootstrap=BOOTSTRAP, panels=[grid.env_panel("open")])
    assert title(maps).startswith("Figure 2: mean evaluation return against training frames")

