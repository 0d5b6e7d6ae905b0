"""What Figure 2 says in words: its title (what the y axes show, the band, the reduced-protocol
warning), each panel's evidence line (seeds and frames its curves rest on) and frame counts in
binary units."""

from __future__ import annotations

import textwrap

from igx.report import grid
from igx.report.cells import Cell
from igx.report.figure_data import families_of, family_cells
from igx.report.stats import Bootstrap

FAMILY_NAMES = {grid.MINIGRID: "Minigrid", grid.VIZDOOM: "ViZDoom", grid.GRAPH: "Section 4 examples"}
TITLE_CHARS_PER_INCH = 13  # of the medium-size title: it wraps to the figure's width


def band_description(band: str, bootstrap: Bootstrap) -> str:
    if band == "std":
        return "band: +/- population std over seeds"
    return f"band: {bootstrap.level:.0%} CI of the mean over seeds (t, skew-corrected, floored by episode noise)"


def frames_text(frames: int) -> str:
    """A frame count in binary units, as the x axis: 16k, 48k, 1M, 1.5M (256 below 1k)."""
    if frames >= 2**20:
        return f"{frames / 2**20:.3g}M"
    if frames >= 2**10:
        return f"{frames / 2**10:.4g}k"
    return str(frames)


def evidence_text(cells: list[Cell]) -> str:
    """What curves rest on: '10 seeds x 1M frames', or '3-10 seeds, 16k-1M frames' where they differ."""
    seeds = sorted({cell.n_seeds for cell in cells})
    frames = sorted({cell.last_frame for cell in cells})
    counted = f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
    counted += " seed" if seeds[-1] == 1 else " seeds"
    if len(frames) == 1:
        return f"{counted} x {frames_text(frames[0])} frames"
    return f"{counted}, {frames_text(frames[0])}-{frames_text(frames[-1])} frames"


def reduced_protocol_text(cells: list[Cell], panels: list[grid.EnvPanel]) -> str | None:
    """'reduced protocol: 3 seeds x 16k frames of the paper's 10 x 1M on Minigrid' where any
    drawn cell of a family has fewer seeds or frames than the paper ran on it (the graph examples:
    than the protocol taken for them); None at the full protocol."""
    shortfalls = []
    for family in families_of(panels):
        protocol = grid.PAPER_PROTOCOL.get(family)
        drawn = family_cells(cells, panels, family)
        if protocol is None or not drawn:
            continue
        frames, seeds = protocol
        if all(cell.n_seeds >= seeds and cell.last_frame >= frames for cell in drawn):
            continue
        protocol_text = f"{seeds} x {frames_text(frames)}"
        if family == grid.GRAPH:  # the paper gives no protocol for them
            shortfalls.append(f"{evidence_text(drawn)} of the {protocol_text} taken for the {FAMILY_NAMES[family]}")
        else:
            shortfalls.append(f"{evidence_text(drawn)} of the paper's {protocol_text} on "
                              f"{FAMILY_NAMES.get(family, family)}")
    return "reduced protocol: " + "; ".join(shortfalls) if shortfalls else None


def title_text(band: str, bootstrap: Bootstrap, reduced: str | None, width_inches: float,
               families: set[str] = frozenset()) -> str:
    """The figure's title, each line wrapped to the figure's width; what the y axes show (ViZDoom
    panels show the success rate)."""
    if families == {grid.VIZDOOM}:
        measure = "success rate"
    elif grid.VIZDOOM in families:
        measure = "mean evaluation return (ViZDoom: success rate)"
    else:
        measure = "mean evaluation return"
    lines = [f"Figure 2: {measure} against training frames", band_description(band, bootstrap)]
    if reduced:
        lines.append(reduced)
    chars = max(30, int(width_inches * TITLE_CHARS_PER_INCH))
    return "\n".join(textwrap.fill(line, chars) for line in lines)
