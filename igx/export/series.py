"""The curves every exporter writes for a run: its evaluation points and its training metrics,
each as one series of (frames, value) under a tag."""

from __future__ import annotations

from collections import defaultdict

EVALUATION_TAGS = {"eval/return_mean": "return_mean", "eval/success_rate": "success_rate",
                   "eval/episode_length_mean": "episode_length_mean"}


def series_of(registry, run, evaluations) -> dict[str, list[tuple[int, float]]]:
    """tag -> [(frames, value)] by frames: the evaluation curve (`evaluations`, the run's points)
    and every training metric under its registry key (a NaN stays NaN)."""
    series: dict[str, list[tuple[int, float]]] = defaultdict(list)
    for point in evaluations:
        for tag, name in EVALUATION_TAGS.items():
            series[tag].append((point.frames, float(getattr(point, name))))
    for key, frames, value in registry.metrics(run.id):
        series[key].append((frames, value))
    return dict(series)
