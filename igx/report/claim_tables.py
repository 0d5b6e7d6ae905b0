"""The claims report as tables: one row per claim, then one row per comparison behind it."""

from __future__ import annotations

from igx.report.claims import METHOD, ClaimResult, ClaimsReport
from igx.report.evidence import frames_text
from igx.report.tables import TableModel, fmt_interval
from igx.report.verdicts import INSUFFICIENT, VERDICTS, PartResult


def span(values: list[int]) -> str:
    low, high = min(values), max(values)
    return str(low) if low == high else f"{low}-{high}"


def basis(result: ClaimResult) -> str:
    """What the claim rests on: '3 supported; 3-10 seeds per cell (paper 10), 524288-1048576 frames
    (50-100% of the paper's 1048576 (2^20)), evaluated every 8192 frames, 512 episodes'."""
    counts = result.counts()
    tally = ", ".join(f"{counts[v]} {v}" for v in VERDICTS if v in counts) or "nothing to compare"
    cells = list({(c["env"], c["algo"], c["group"]): c for part in result.parts for c in part.cells}.values())
    if not cells:
        return tally
    seeds = span([c['seeds'] for c in cells])
    words = [f"{seeds} seed{'' if seeds == '1' else 's'} per cell"]
    paper_seeds = {c["paper_seeds"] for c in cells if c["paper_seeds"]}
    if paper_seeds:
        words[-1] += f" (paper {span(sorted(paper_seeds))})"
    frames = f"{span([c['frames'] for c in cells])} frames per run"
    fractions = [c["frames_fraction"] for c in cells if c["frames_fraction"] is not None]
    paper_frames = {c["paper_frames"] for c in cells if c["paper_frames"]}
    if fractions and len(paper_frames) == 1:
        shares = dict.fromkeys(share(fraction) for fraction in (min(fractions), max(fractions)))
        frames += f" ({'-'.join(shares)} of the paper's {frames_text(paper_frames.pop())})"
    words.append(frames)
    every = sorted({c["eval_every"] for c in cells if c["eval_every"]})
    episodes = sorted({e for c in cells for e in c["episodes"]})
    if every:
        words.append(f"evaluated every {'/'.join(map(str, every))} frames, "
                     f"{'/'.join(map(str, episodes))} episodes")
    return f"{tally}; " + ", ".join(words)


def share(fraction: float) -> str:
    """0.5 -> '50%', 0.00195 -> '0.2%': small shares keep a significant digit."""
    return f"{fraction:.0%}" if fraction >= 0.1 else f"{fraction:.1%}" if fraction >= 0.001 else f"{fraction:.2g}"


def runs_text(part: PartResult) -> str:
    if part.verdict == INSUFFICIENT:
        return "; ".join([*part.reasons, *(f"run: {command}" for command in part.commands)])
    return "; ".join(f"{c['algo']} on {c['env']}: {c['seeds']} seeds, {c['frames']} frames (group {c['group']})"
                     for c in part.cells)


def p_text(part: PartResult) -> str:
    if part.p_value is None:
        return "-"
    return f"{part.p_value:.3g} / {part.p_holm:.3g}"


def claims_tables(report: ClaimsReport) -> list[TableModel]:
    caption = (f"{report.bootstrap.level:.0%} intervals per comparison; {METHOD}; gates: at least "
               f"{report.gates.min_seeds} seeds and {report.gates.min_frames_fraction:g} of the paper's "
               "frames per run")
    summary = TableModel("the paper's claims", ["claim", "verdict", "statement", "basis"], caption=caption)
    details = TableModel("comparisons behind each claim",
                         ["claim", "comparison", "estimate [CI]", "threshold", "p / Holm", "verdict", "evidence"],
                         caption=caption)
    for index, result in enumerate(report.results):
        summary.rows.append([result.id, result.verdict_text, result.text, basis(result)])
        for part in result.parts:
            estimate = "-" if part.interval is None else fmt_interval(part.interval)
            threshold = "-" if part.threshold is None else f"{part.threshold:.4g}"
            details.rows.append([result.id, part.text, estimate, threshold, p_text(part), part.verdict,
                                 runs_text(part)])
        if result.parts and index < len(report.results) - 1:
            details.sections.append(len(details.rows) - 1)
    return [summary, details]


def claims_rows(report: ClaimsReport) -> list[dict]:
    """Long format for CSV: one row per comparison with its claim's verdict."""
    rows = []
    for result in report.results:
        for part in result.parts:
            interval = part.interval
            rows.append({"claim": result.id, "claim_verdict": result.verdict_text, "comparison": part.text,
                         "verdict": part.verdict,
                         "estimate": None if interval is None else interval.estimate,
                         "low": None if interval is None else interval.low,
                         "high": None if interval is None else interval.high,
                         "threshold": part.threshold, "p_value": part.p_value, "p_holm": part.p_holm,
                         "runs": runs_text(part), "commands": " && ".join(part.commands)})
    return rows


def claims_warnings(report: ClaimsReport) -> list[str]:
    return [f"{result.id}: {warning}" for result in report.results for warning in result.warnings]


def claims_commands(report: ClaimsReport) -> list[str]:
    """Every `igx run` line that would make an insufficient claim decidable, once each."""
    return list(dict.fromkeys(c for result in report.results for c in result.commands))
