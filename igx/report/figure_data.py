"""What Figure 2 draws, as data: each panel's curves (the mean over seeds and its band, one curve
per algorithm and configuration group, told apart by line style) and each family's x range.

No matplotlib here: `figure.py` draws these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from igx.report import grid
from igx.report.cells import Cell
from igx.report.intervals import cell_bounds
from igx.report.stats import Bootstrap

# Further configuration groups of one algorithm: its own style first, then these in turn
GROUP_LINESTYLES = ("-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)))
DEFAULT_SPAN = 2**20  # x range of a family with neither a paper budget nor drawn runs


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
    marker: str = "o"


def curve_of(cell: Cell, band: str, bootstrap: Bootstrap, label: str, linestyle: object = "-") -> Curve:
    """The mean curve of a cell and its band: at each point the interval of the mean over seeds
    that `igx compare` gives a cell (t over seeds, floored by the episodes' noise; none for one
    seed), or the paper's mean +/- population std."""
    scores = cell.scores
    mean = scores.mean(axis=0)
    if band == "std":
        spread = scores.std(axis=0)  # population std (ddof 0), as the paper's band
        low, high = mean - spread, mean + spread
    elif cell.n_seeds < 2:
        low, high = mean, mean  # one seed: no interval to draw
    else:
        noise = cell.point_noise_var(grid.uses_success_rate(cell.env))
        low, high = cell_bounds(scores.T, None if noise is None else noise.T, bootstrap.level)
    style = grid.algorithm_style(cell.algo)
    return Curve(cell.env, cell.algo, cell.group, label, style.color, linestyle, cell.frames,
                 mean, low, high, cell.n_seeds, style.marker)


def group_linestyles(algo: str) -> list[object]:
    """Line styles of an algorithm's configuration groups: its own, then the others."""
    own = grid.algorithm_style(algo).linestyle
    return [own, *(style for style in GROUP_LINESTYLES if style != own)]


def panel_curves(cells: list[Cell], band: str, bootstrap: Bootstrap) -> list[Curve]:
    """Curves of one panel; an algorithm with several groups gets one curve per group, labelled
    by its group hash and told apart by line style (the marker stays the algorithm's)."""
    by_algo: dict[str, list[Cell]] = {}
    for cell in sorted(cells, key=lambda c: (grid.algorithm_order(c.algo), c.group)):
        by_algo.setdefault(cell.algo, []).append(cell)
    curves = []
    for algo, groups in by_algo.items():
        name = grid.algorithm_style(algo).paper_name
        styles = group_linestyles(algo)
        for index, cell in enumerate(groups):
            label = name if len(groups) == 1 else f"{name} [group {cell.group}]"
            curves.append(curve_of(cell, band, bootstrap, label, styles[index % len(styles)]))
    return curves


def families_of(panels: list[grid.EnvPanel]) -> list[str]:
    """The panels' families, in the order their panels come."""
    return list(dict.fromkeys(panel.family for panel in panels))


def family_cells(cells: list[Cell], panels: list[grid.EnvPanel], family: str) -> list[Cell]:
    envs = {panel.id for panel in panels if panel.family == family}
    return [cell for cell in cells if cell.env in envs]


def family_spans(cells: list[Cell], panels: list[grid.EnvPanel]) -> dict[str, int]:
    """One x range per family: the paper's frame budget (`grid.PAPER_PROTOCOL`) or the family's
    longest drawn run, whichever is longer; a family without a budget: its longest run."""
    spans = {}
    for family in families_of(panels):
        longest = [cell.last_frame for cell in family_cells(cells, panels, family)]
        protocol = grid.PAPER_PROTOCOL.get(family)
        budget = [protocol[0]] if protocol else []
        spans[family] = max([*longest, *budget]) if longest or budget else DEFAULT_SPAN
    return spans
