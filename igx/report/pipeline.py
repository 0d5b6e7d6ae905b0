"""What `igx compare` does, as functions of a registry: select, align, summarise, draw, judge.

The CLI parses options into a `Query` and renders what these return; the benchmark calls them
directly.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from igx.report import grid
from igx.report.cells import Cell, build_cells, protocol_notes, selection_notes
from igx.report.claims import ClaimsReport, evaluate_claims
from igx.report.evidence import Gates, departures
from igx.report.figure import build_figure2
from igx.report.figure_output import figure2_gaps, figure_paths, fill_command, save_figure
from igx.report.frame import load_frame
from igx.report.stats import Bootstrap
from igx.report.summary import Comparison, summarise


@dataclass(frozen=True)
class Query:
    """Which runs count: filters (None: all) and the frames cut-off. `defaults(algo, env)` gives
    igx's default configuration (the CLI passes `igx.agents.config`'s: `igx.report` never imports
    `igx.agents`), so that cells run with other settings are told apart; None: not checked."""

    envs: list[str] | None = None
    algos: list[str] | None = None
    groups: list[str] | None = None
    include_running: bool = False
    frames_at: int | None = None
    defaults: Callable[[str, str], dict] | None = None


def select_cells(registry, query: Query) -> tuple[list[Cell], list[str]]:
    """The aligned cells of the runs that count, and notes on what the selection left out."""
    selection = load_frame(registry, envs=query.envs, algos=query.algos, groups=query.groups,
                           include_running=query.include_running, frames_at=query.frames_at)
    cells = build_cells(selection.frame, selection.configs)
    if query.defaults is not None:
        cells = [dataclasses.replace(cell, departures=departures(cell.config, query.defaults(cell.algo, cell.env)))
                 for cell in cells]
    return cells, selection_notes(selection)


def compare(registry, query: Query, bootstrap: Bootstrap) -> Comparison:
    cells, notes = select_cells(registry, query)
    return summarise(cells, bootstrap, notes, named_groups=query.groups is not None)


def judge_claims(registry, query: Query, bootstrap: Bootstrap, gates: Gates | None = None) -> ClaimsReport:
    gates = dataclasses.replace(gates or Gates(), named_groups=query.groups is not None)
    return evaluate_claims(compare(registry, query, bootstrap), gates)


@dataclass
class Figure2Result:
    figure: object  # matplotlib.figure.Figure
    paths: list[Path]
    commands: list[str]  # `igx run` lines that would fill the grid's gaps
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        return {"paths": [str(p) for p in self.paths], "commands": self.commands, "notes": self.notes}


def figure_panels(query: Query) -> list[grid.EnvPanel]:
    """Figure 2's ten panels, or the environments asked for (in the paper's order)."""
    if query.envs is None:
        return grid.figure2_panels()
    return [grid.env_panel(env) for env in sorted(set(query.envs), key=grid.env_order)]


def gap_commands(cells: list[Cell], panels: list[grid.EnvPanel], query: Query) -> tuple[list[str], list[str]]:
    """`igx run` lines for the grid's (env, algo) pairs without runs; a note for panels whose
    environment cannot be trained yet. One picked group has no gaps to speak of."""
    if query.groups is not None:
        return [], []
    algos = [a for a in grid.grid_algorithm_ids() if query.algos is None or a in query.algos]
    gaps = figure2_gaps(cells, panels, algos)
    available = {panel.id for panel in panels if panel.available}
    commands = [fill_command(env, algo) for env, algo in gaps if env in available]
    unbuilt = sorted({env for env, _ in gaps if env not in available}, key=grid.env_order)
    notes = [f"{', '.join(grid.env_panel(env).paper_name for env in unbuilt)}: environment not built yet, "
             "so no `igx run` line for it"] if unbuilt else []
    return commands, notes


def figure2(registry, query: Query, *, band: str, bootstrap: Bootstrap, out: Path | None,
            home: Path) -> Figure2Result:
    """Draw Figure 2 from the registry, save it as PNG and PDF, list what would fill its gaps."""
    cells, notes = select_cells(registry, query)
    panels = figure_panels(query)
    shown = {panel.id for panel in panels}
    drawn = [cell for cell in cells if cell.env in shown]
    figure = build_figure2(drawn, band=band, bootstrap=bootstrap, panels=panels)
    paths = save_figure(figure, figure_paths(out, home))
    commands, gap_notes = gap_commands(drawn, panels, query)
    cell_notes = [note for cell in drawn for note in cell.notes]
    return Figure2Result(figure, paths, commands, [*notes, *cell_notes, *protocol_notes(drawn), *gap_notes])
