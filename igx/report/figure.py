"""Figure 2: one panel per environment, one curve per algorithm, reference lines, shared legend.

The curve is the mean over seeds of each evaluation's mean return (ViZDoom: success rate) against
training frames; the band is a 95% bootstrap interval of that mean by default, or the paper's
+/- population standard deviation over seeds (`band="std"`), drawn with the paper's alpha of 0.3.

Built on `matplotlib.figure.Figure` with an explicit Agg canvas rather than pyplot: no global
figure state, no display needed, and the caller gets the Figure object back before it is saved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from igx.report import grid
from igx.report.cells import Cell
from igx.report.stats import Bootstrap, mean_samples, percentile_band

BANDS = ("ci", "std")
BAND_ALPHA = 0.3  # the original plot_results.py
PANEL_COLUMNS = 5
GROUP_LINESTYLES = ("-", (0, (5, 1)), "-.", (0, (1, 1)))  # several groups of one algorithm
REFERENCE_COLOR = "slategray"
FIGURE_NAME = "figure2"
LEGEND_COLUMNS = 5
LEGEND_ROW_INCHES = 0.22
LEGEND_ENTRY_INCHES = 3.0  # the longest label, "agent-optimal upper bound V*_L (full memory)"
MIN_WIDTH_INCHES = 8.0  # room for the title and two legend entries when few panels are drawn
DPI = 120


@dataclass(frozen=True)
class Curve:
    env: str
    algo: str
    group: str
    label: str
    color: str
    linestyle: object
    frames: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    n_seeds: int


def curve_of(cell: Cell, band: str, bootstrap: Bootstrap, label: str, linestyle: object = "-") -> Curve:
    """The mean curve of a cell and its band: bootstrap interval of the mean, or mean +/- std."""
    scores = cell.scores
    mean = scores.mean(axis=0)
    if band == "std":
        spread = scores.std(axis=0)  # population std (ddof 0), as the paper's band
        low, high = mean - spread, mean + spread
    else:
        samples = mean_samples(scores, bootstrap, "curve", cell.env, cell.algo, cell.group)
        low, high = percentile_band(samples, bootstrap.level)
    style = grid.algorithm_style(cell.algo)
    return Curve(cell.env, cell.algo, cell.group, label, style.color, linestyle, cell.frames,
                 mean, low, high, cell.n_seeds)


def panel_curves(cells: list[Cell], band: str, bootstrap: Bootstrap) -> list[Curve]:
    """Curves of one panel; an algorithm with several groups gets one curve per group, labelled
    by its group hash and told apart by line style."""
    by_algo: dict[str, list[Cell]] = {}
    for cell in sorted(cells, key=lambda c: (grid.algorithm_order(c.algo), c.group)):
        by_algo.setdefault(cell.algo, []).append(cell)
    curves = []
    for algo, groups in by_algo.items():
        name = grid.algorithm_style(algo).paper_name
        for index, cell in enumerate(groups):
            label = name if len(groups) == 1 else f"{name} [group {cell.group}]"
            style = GROUP_LINESTYLES[index % len(GROUP_LINESTYLES)]
            curves.append(curve_of(cell, band, bootstrap, label, style))
    return curves


def band_description(band: str, bootstrap: Bootstrap) -> str:
    if band == "std":
        return "band: +/- population std over seeds"
    return (f"band: {bootstrap.level:.0%} bootstrap CI of the mean over seeds "
            f"({bootstrap.resamples} resamples, seed {bootstrap.seed})")


def build_figure2(cells: list[Cell], *, band: str = "ci", bootstrap: Bootstrap | None = None,
                  panels: list[grid.EnvPanel] | None = None):
    """The Figure (not saved): a panel per environment of `panels` (default: Figure 2's ten)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    bootstrap = bootstrap or Bootstrap()
    panels = grid.figure2_panels() if panels is None else panels
    columns = max(1, min(PANEL_COLUMNS, len(panels)))
    rows = max(1, math.ceil(len(panels) / columns))
    figure = Figure(figsize=(max(MIN_WIDTH_INCHES, 3.3 * columns), 2.7 * rows + 1.4))
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for index, (ax, panel) in enumerate(zip(axes, panels)):
        draw_panel(ax, panel, [c for c in cells if c.env == panel.id], band, bootstrap,
                   first_column=index % columns == 0, bottom_row=index >= len(panels) - columns)
    for ax in axes[len(panels):]:
        ax.set_axis_off()
    shared = share_y_tick_labels(axes[:len(panels)], columns)
    legend_rows = add_shared_legend(figure, axes[:len(panels)])
    figure.suptitle(f"Figure 2: mean evaluation return against training frames\n{band_description(band, bootstrap)}",
                    fontsize="medium")
    fit_margins(figure, legend_rows, shared)
    return figure


def share_y_tick_labels(axes, columns: int) -> bool:
    """Where a row's panels share their y range, only its first panel keeps y tick labels
    (fewer labels to read, and to draw). True when every row shares."""
    every_row = True
    for start in range(0, len(axes), columns):
        row = axes[start:start + columns]
        if all(ax.get_ylim() == row[0].get_ylim() for ax in row):
            for ax in row[1:]:
                ax.tick_params(labelleft=False)
        else:
            every_row = False
    return every_row


def fit_margins(figure, legend_rows: int, shared_y: bool) -> None:
    """Fixed margins in inches (title on top, axis labels and legend below): a layout engine
    would cost as much as drawing the figure, twice (PNG and PDF)."""
    width, height = figure.get_size_inches()
    bottom = (0.55 + LEGEND_ROW_INCHES * legend_rows) / height
    figure.subplots_adjust(left=0.7 / width, right=1.0 - 0.25 / width, top=1.0 - 0.8 / height,
                           bottom=bottom, wspace=0.12 if shared_y else 0.3, hspace=0.42)


def draw_panel(ax, panel: grid.EnvPanel, cells: list[Cell], band: str, bootstrap: Bootstrap,
               *, first_column: bool, bottom_row: bool) -> None:
    from matplotlib.ticker import FuncFormatter, MultipleLocator

    ax.set_title(panel.paper_name)
    curves = panel_curves(cells, band, bootstrap)
    for curve in curves:
        line, = ax.plot(curve.frames, curve.mean, color=curve.color, linestyle=curve.linestyle,
                        linewidth=1.4, label=curve.label)
        line.set_gid(f"curve:{curve.algo}:{curve.group}")
        ax.fill_between(curve.frames, curve.low, curve.high, color=curve.color, alpha=BAND_ALPHA,
                        linewidth=0)
    for reference in grid.reference_lines(panel.id):
        line = ax.axhline(reference.value, color=REFERENCE_COLOR, linestyle=reference.linestyle,
                          linewidth=1.0, label=reference.label)
        line.set_gid(f"reference:{reference.label}")
        if reference.low is not None and reference.high is not None:
            ax.axhspan(reference.low, reference.high, color=REFERENCE_COLOR, alpha=0.15, linewidth=0)
    if not cells:
        why = "" if panel.available else "\n(environment not built yet)"
        ax.text(0.5, 0.5, f"no runs{why}", transform=ax.transAxes, ha="center", va="center",
                color="0.35", gid="no-runs")
    protocol = grid.PAPER_PROTOCOL.get(panel.family, (2**20, 0))[0]
    right = max([protocol if not cells else 0, *(c.last_frame for c in cells)])
    ax.set_xlim(0, right)
    step = frames_tick_step(right)
    ax.xaxis.set_major_locator(MultipleLocator(step))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda value, _: frames_label(value, step)))
    # the paper's [0, 1], with room for a line at 1; graph returns can go below 0 (step costs)
    lowest = min([0.0, *(float(c.mean.min()) for c in curves)])
    ax.set_ylim(0.0 if lowest >= 0 else lowest - 0.02, 1.02)
    ax.yaxis.set_major_locator(MultipleLocator(0.25))
    ax.grid(alpha=0.25)
    if bottom_row:
        ax.set_xlabel("training frames")
    if first_column or panel.family == grid.VIZDOOM:
        ax.set_ylabel("success rate" if panel.family == grid.VIZDOOM else "mean evaluation return")


def frames_tick_step(right: float) -> int:
    """A power of two giving 4 to 7 ticks up to `right` (frame counts are powers of two)."""
    return 2 ** max(0, math.floor(math.log2(max(right, 4) / 4)))


def frames_label(value: float, step: int) -> str:
    """Tick labels in binary units: 0, 256k, 512k, 768k, 1M; 0.5M steps once ticks pass 1M."""
    if not value:
        return "0"
    if step >= 2**19 or value % 2**20 == 0:
        return f"{value / 2**20:g}M"
    return f"{value / 2**10:g}k"


def add_shared_legend(figure, axes) -> int:
    """One legend for every panel: algorithms in the grid's order, then the reference lines.
    Returns its number of rows."""
    handles: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    if not handles:
        return 0
    curves = [label for label, h in handles.items() if not str(h.get_gid()).startswith("reference:")]
    references = [label for label in handles if label not in curves]
    labels = curves + references
    fitting = int(figure.get_figwidth() // LEGEND_ENTRY_INCHES)  # entries side by side that fit
    columns = max(1, min(LEGEND_COLUMNS, len(labels), fitting))
    figure.legend([handles[label] for label in labels], labels, loc="lower center",
                  bbox_to_anchor=(0.5, 0.0), ncols=columns, fontsize="small", frameon=False)
    return math.ceil(len(labels) / columns)


def figure_paths(out: Path | None, home: Path) -> tuple[Path, Path]:
    """(png, pdf): `out` with both suffixes ('.png'/'.pdf' or none given), inside `out` if it is a
    directory, else `$IGX_HOME/figures/figure2.*`."""
    if out is None:
        stem = home / "figures" / FIGURE_NAME
    elif out.is_dir():
        stem = out / FIGURE_NAME
    elif out.suffix.lower() in (".png", ".pdf"):
        stem = out.with_suffix("")
    else:
        stem = out
    return stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".pdf")


def save_figure(figure, paths: tuple[Path, Path], dpi: int = DPI) -> list[Path]:
    from igx.runs.paths import ensure_dir

    saved = []
    for path in paths:
        ensure_dir(path.parent, what="figure directory")
        # PNG: light zlib compression; the default level triples encoding time for ~10% in size
        extra = {"pil_kwargs": {"compress_level": 1}} if path.suffix == ".png" else {}
        figure.savefig(path, dpi=dpi, **extra)
        saved.append(path)
    return saved


def figure2_gaps(cells: list[Cell], panels: list[grid.EnvPanel], algos: list[str]) -> list[tuple[str, str]]:
    """(env, algo) pairs of the grid with no runs at all, panel by panel."""
    present = {(c.env, c.algo) for c in cells}
    return [(panel.id, algo) for panel in panels for algo in algos if (panel.id, algo) not in present]


def fill_command(env: str, algo: str) -> str:
    """The `igx run` line that fills a gap with the paper's number of seeds."""
    protocol = grid.paper_protocol(env)
    seeds = protocol[1] if protocol else 10
    return f"igx run --algo {algo} --env {env} --seeds {seeds}"
