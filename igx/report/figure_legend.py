"""Figure 2's one legend for all its panels: algorithms in the grid's order, then the reference
lines, as many entries a row as the figure's width holds."""

from __future__ import annotations

from igx.report import grid

LEGEND_COLUMNS = 5
LEGEND_SIDE_INCHES = 0.1  # kept clear on each side of the legend


def add_shared_legend(figure, axes) -> float:
    """One legend for every panel: algorithms in the grid's order, then the reference lines; each
    entry shows its marker and line style. As many entries side by side as the figure's width
    holds (measured, not guessed: mathtext labels vary): a narrow figure gets more rows.
    Returns its height in inches (0 without entries)."""
    handles: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    if not handles:
        return 0.0
    curves = [label for label, h in handles.items() if str(h.get_gid()).startswith("curve:")]
    # the grid's order, whichever panel an algorithm first appears in (gid: "curve:algo:group")
    curves.sort(key=lambda label: curve_order(handles[label].get_gid()))
    references = [label for label in handles if label not in curves]
    labels = curves + references
    renderer = figure.canvas.get_renderer()
    for columns in range(min(LEGEND_COLUMNS, len(labels)), 0, -1):
        legend = figure.legend([handles[label] for label in labels], labels, loc="lower center",
                               numpoints=1, bbox_to_anchor=(0.5, 0.0), ncols=columns, fontsize="small",
                               frameon=False)
        box = legend.get_window_extent(renderer)
        if box.width <= figure.bbox.width - 2 * LEGEND_SIDE_INCHES * figure.dpi or columns == 1:
            return box.height / figure.dpi
        legend.remove()
    raise AssertionError("unreachable: one column always returns")


def curve_order(gid: str) -> tuple:
    _, algo, group = gid.split(":", 2)
    return (*grid.algorithm_order(algo), group)
