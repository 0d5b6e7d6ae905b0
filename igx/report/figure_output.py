"""What `igx compare --figure 2` writes and suggests besides the drawing: the PNG and PDF paths and
files, and the grid's gaps with the `igx run` lines that fill them."""

from __future__ import annotations

from pathlib import Path

from igx.report import grid
from igx.report.cells import Cell

FIGURE_NAME = "figure2"
DPI = 120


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
