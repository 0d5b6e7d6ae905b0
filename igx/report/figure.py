"""Figure 2: one panel per environment, one curve per algorithm, reference lines, shared legend.

The curve is the mean over seeds of each evaluation's mean return (ViZDoom: success rate) against
training frames; the band is a 95% bootstrap interval of that mean by default, or the paper's
+/- population standard deviation over seeds (`band="std"`), drawn with the paper's alpha of 0.3.

Drawn to be read as a paper's figure, and not mistaken for more than it shows:
- every curve has its algorithm's marker (a few per curve, staggered between algorithms) and line
  style as well as its colour (`grid.AlgorithmStyle`), so it reads in greyscale and for
  colour-blind readers, and a series of a single evaluation is a visible point;
- the y axis leaves room below 0, where an algorithm that learns nothing lies, and curves are
  drawn above bands and reference lines;
- panels of one family (Minigrid, ViZDoom, the graph examples) share one x range: the paper's
  frame budget or the family's longest drawn run, whichever is longer, so panels compare at a glance;
- each panel says under its title how many seeds and frames its curves rest on, and the title
  says "reduced protocol" (and by how much) when any drawn cell has fewer seeds or frames than
  the paper ran, so a screenshot cannot pass as a full reproduction;
- panels keep one size however many are drawn: the figure is sized to its panels, and the legend
  takes more rows, not more width, when few are drawn.

Built on `matplotlib.figure.Figure` with an explicit Agg canvas rather than pyplot: no global
figure state, no display needed, and the caller gets the Figure object back before it is saved.
Margins are fixed in inches rather than left to a layout engine, which would cost as much as
drawing the figure, twice (PNG and PDF).

This module lays the figure out and draws it; what it draws is in `figure_data.py` (curves, the
families' x ranges), its words in `figure_text.py` (title, evidence lines), its legend in
`figure_legend.py`, and the files it is saved to in `figure_output.py`.
"""

from __future__ import annotations

import math

import numpy as np

from igx.report import grid
from igx.report.cells import Cell
from igx.report.figure_data import Curve, family_spans, panel_curves
from igx.report.figure_legend import add_shared_legend
from igx.report.figure_text import evidence_text, reduced_protocol_text, title_text
from igx.report.stats import Bootstrap

BANDS = ("ci", "std")
BAND_ALPHA = 0.3  # the original plot_results.py
PANEL_COLUMNS = 5
REFERENCE_COLOR = "slategray"
Y_FLOOR = -0.05  # room below 0: a curve at exactly 0 must not vanish into the x axis
MARKERS_PER_CURVE = 8  # at most about this many markers on a curve: readable at 16 or 128 points
MARKER_SIZE = 4.5
MARKER_SCALE = {"*": 1.5}  # a star of the same size looks smaller than the other markers
BAND_ZORDER, REFERENCE_ZORDER, CURVE_ZORDER = 1.0, 1.5, 2.5
# Sizes in inches: a panel is the same size in a one-panel figure as in the full grid.
PANEL_WIDTH_INCHES, PANEL_HEIGHT_INCHES = 2.85, 2.0
LEFT_INCHES, RIGHT_INCHES = 0.7, 0.25  # y tick labels and axis label; the last tick label
SHARED_Y_GAP_INCHES, OWN_Y_GAP_INCHES = 0.35, 0.85  # between columns, without and with y tick labels
ROW_GAP_INCHES = 0.85  # x tick labels, then the next row's title and evidence line
PANEL_HEADER_INCHES = 0.45  # a panel's title and evidence line, above the first row
TITLE_LINE_INCHES, TITLE_TOP_INCHES = 0.2, 0.08
BOTTOM_INCHES = 0.5  # x tick labels and axis label of the bottom row
LEGEND_GAP_INCHES = 0.0  # the legend box has its own border padding
PANEL_TITLE_PAD_POINTS = 13  # room under a panel's title for its evidence line
EVIDENCE_GAP_POINTS = 3


def build_figure2(cells: list[Cell], *, band: str = "ci", bootstrap: Bootstrap | None = None,
                  panels: list[grid.EnvPanel] | None = None):
    """The Figure (not saved): a panel per environment of `panels` (default: Figure 2's ten)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    bootstrap = bootstrap or Bootstrap()
    panels = grid.figure2_panels() if panels is None else panels
    shown = {panel.id for panel in panels}
    cells = [cell for cell in cells if cell.env in shown]
    columns = max(1, min(PANEL_COLUMNS, len(panels)))
    rows = max(1, math.ceil(len(panels) / columns))
    # the final size is set once the legend's and title's rows are known; text sizes are in points
    figure = Figure(figsize=(3.3 * columns, 2.7 * rows + 1.4))
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    spans = family_spans(cells, panels)
    for index, (ax, panel) in enumerate(zip(axes, panels)):
        draw_panel(ax, panel, [c for c in cells if c.env == panel.id], band, bootstrap,
                   span=spans[panel.family], first_column=index % columns == 0,
                   bottom_row=index >= len(panels) - columns)
    for ax in axes[len(panels):]:
        ax.set_axis_off()
    shared = share_y_tick_labels(axes[:len(panels)], columns)
    column_gap = SHARED_Y_GAP_INCHES if shared else OWN_Y_GAP_INCHES
    width = LEFT_INCHES + columns * PANEL_WIDTH_INCHES + (columns - 1) * column_gap + RIGHT_INCHES
    figure.set_size_inches(width, figure.get_figheight())
    legend_height = add_shared_legend(figure, axes[:len(panels)])
    title = title_text(band, bootstrap, reduced_protocol_text(cells, panels), width,
                       {panel.family for panel in panels})
    title_lines = title.count("\n") + 1
    top = TITLE_TOP_INCHES + TITLE_LINE_INCHES * title_lines + PANEL_HEADER_INCHES
    bottom = BOTTOM_INCHES + (legend_height + LEGEND_GAP_INCHES if legend_height else 0.0)
    height = top + rows * PANEL_HEIGHT_INCHES + (rows - 1) * ROW_GAP_INCHES + bottom
    figure.set_size_inches(width, height)
    figure.suptitle(title, fontsize="medium", y=1.0 - TITLE_TOP_INCHES / height, va="top", gid="figure-title")
    figure.subplots_adjust(left=LEFT_INCHES / width, right=1.0 - RIGHT_INCHES / width,
                           top=1.0 - top / height, bottom=bottom / height,
                           wspace=column_gap / PANEL_WIDTH_INCHES, hspace=ROW_GAP_INCHES / PANEL_HEIGHT_INCHES)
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


def draw_panel(ax, panel: grid.EnvPanel, cells: list[Cell], band: str, bootstrap: Bootstrap,
               *, span: int, first_column: bool, bottom_row: bool) -> None:
    ax.set_title(panel.paper_name, pad=PANEL_TITLE_PAD_POINTS)
    curves = panel_curves(cells, band, bootstrap)
    for order, curve in enumerate(curves):
        draw_curve(ax, curve, order)
    draw_references(ax, panel)
    if cells:
        ax.annotate(evidence_text(cells), xy=(0.5, 1.0), xycoords="axes fraction",
                    xytext=(0, EVIDENCE_GAP_POINTS), textcoords="offset points", ha="center",
                    va="bottom", fontsize="x-small", color="0.3", gid=f"evidence:{panel.id}")
    else:
        why = "" if panel.available else "\n(environment not built yet)"
        ax.text(0.5, 0.5, f"no runs{why}", transform=ax.transAxes, ha="center", va="center",
                color="0.35", gid="no-runs")
    set_frames_axis(ax, span)
    set_score_axis(ax, curves)
    ax.grid(alpha=0.25)
    if bottom_row:
        ax.set_xlabel("training frames")
    if first_column or panel.family == grid.VIZDOOM:
        ax.set_ylabel("success rate" if panel.family == grid.VIZDOOM else "mean evaluation return")


def draw_curve(ax, curve: Curve, order: int) -> None:
    """The mean with markers, above its band; a single evaluation's band is a vertical bar."""
    points = len(curve.frames)
    step = max(1, math.ceil(points / MARKERS_PER_CURVE))
    # staggered: curves of a panel put their markers on different evaluations
    markevery = (order % step, step)
    # unclipped, so markers at the last evaluation are whole (the x range ends at the longest run)
    line, = ax.plot(curve.frames, curve.mean, color=curve.color, linestyle=curve.linestyle,
                    linewidth=1.4, marker=curve.marker, markevery=markevery,
                    markersize=MARKER_SIZE * MARKER_SCALE.get(curve.marker, 1.0), markeredgewidth=0.4,
                    markeredgecolor="white", label=curve.label, zorder=CURVE_ZORDER, clip_on=False)
    line.set_gid(f"curve:{curve.algo}:{curve.group}")
    if points == 1:
        band = ax.vlines(curve.frames, curve.low, curve.high, color=curve.color, alpha=0.6,
                         linewidth=2.0, zorder=BAND_ZORDER)
    else:
        band = ax.fill_between(curve.frames, curve.low, curve.high, color=curve.color, alpha=BAND_ALPHA,
                               linewidth=0, zorder=BAND_ZORDER)
    band.set_gid(f"band:{curve.algo}:{curve.group}")


def draw_references(ax, panel: grid.EnvPanel) -> None:
    for reference in grid.reference_lines(panel.id):
        line = ax.axhline(reference.value, color=REFERENCE_COLOR, linestyle=reference.linestyle,
                          linewidth=1.0, label=reference.label, zorder=REFERENCE_ZORDER)
        line.set_gid(f"reference:{reference.label}")
        if reference.low is not None and reference.high is not None:
            ax.axhspan(reference.low, reference.high, color=REFERENCE_COLOR, alpha=0.15, linewidth=0,
                       zorder=BAND_ZORDER)


def set_frames_axis(ax, span: int) -> None:
    from matplotlib.ticker import FuncFormatter, MultipleLocator

    ax.set_xlim(0, span)
    step = frames_tick_step(span)
    ax.xaxis.set_major_locator(MultipleLocator(step))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda value, _: frames_label(value, step)))


def set_score_axis(ax, curves: list[Curve]) -> None:
    """The paper's [0, 1] with room for a line at 1 and below 0; wider where means go beyond
    (graph returns can go below 0: step costs)."""
    from matplotlib.ticker import MaxNLocator, MultipleLocator

    lowest = min([0.0, *(float(np.min(c.mean)) for c in curves)])
    highest = max([1.0, *(float(np.max(c.mean)) for c in curves)])
    bottom, top = lowest + Y_FLOOR, highest + 0.02
    ax.set_ylim(bottom, top)
    ax.yaxis.set_major_locator(MultipleLocator(0.25) if top - bottom <= 2.0 else MaxNLocator(6))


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
