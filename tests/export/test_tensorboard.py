"""`igx export tensorboard`: read back with TensorBoard's own reader, point for point, including
incremental re-exports (no point twice) and --follow until the runs end."""

from __future__ import annotations

import math
import sys
import threading
import time

import numpy as np
import pytest

from clitools import igx
from export.runs_data import add_group, require, write_points
from igx.runs.registry import Registry

EVALUATION_TAGS = {"eval/return_mean": "return_mean", "eval/success_rate": "success_rate",
                   "eval/episode_length_mean": "episode_length_mean"}


def read_back(folder):
    """tag -> [(step, value)] of one TensorBoard run, and its hparams, as TensorBoard reads them."""
    require("tensorboard", "tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import plugin_data_pb2

    reader = EventAccumulator(str(folder), size_guidance={"scalars": 0, "tensors": 0})
    reader.Reload()
    scalars = {tag: [(event.step, event.value) for event in reader.Scalars(tag)] for tag in reader.Tags()["scalars"]}
    content = reader.SummaryMetadata("_hparams_/session_start_info").plugin_data.content
    start = plugin_data_pb2.HParamsPluginData.FromString(content).session_start_info
    hparams = {key: value.WhichOneof("kind") and getattr(value, value.WhichOneof("kind")) for key, value in start.hparams.items()}
    return scalars, hparams, start.group_name


def expected_series(registry, run_id):
    series = {tag: [(p.frames, getattr(p, name)) for p in registry.evaluations(run_id)] for tag, name in EVALUATION_TAGS.items()}
    for key, frames, value in registry.metrics(run_id):
        series.setdefault(key, []).append((frames, value))
    return series


def assert_same_points(got, expected) -> None:
    assert sorted(got) == sorted(expected)
    for tag, points in expected.items():
        assert [step for step, _ in got[tag]] == [frames for frames, _ in points], tag  # each step once, in order
        for (_, value), (_, want) in zip(got[tag], points):
            stored = float(np.float32(want))  # TensorBoard keeps scalars as 32-bit floats
            assert (math.isnan(value) and math.isnan(stored)) or value == stored, (tag, value, want)


def run_folder(root, registry, run_id):
    run = registry.get(run_id)
    return root / run.env / run.algo / run.group / f"s{run.seed}"


def test_export_reads_back_point_for_point_and_again_adds_only_new_points(homes, tmp_path):
    registry = homes.use("home")
    live = add_group(registry, env="example_1", algo="ppo", seeds=[0], points=3, status="running")[0]
    done = add_group(registry, env="late_explore", algo="bc", seeds=[2], points=4, config={"hidden": [64, 64]})[0]
    logdir = tmp_path / "tb"
    first = igx("export", "tensorboard", str(logdir))
    assert first.exit_code == 0, first.output
    for run_id in (live, done):
        scalars, hparams, group = read_back(run_folder(logdir, registry, run_id))
        assert_same_points(scalars, expected_series(registry, run_id))
        run = registry.get(run_id)
        assert group == run.group and "seed" not in hparams
        assert hparams["lr"] == run.config["lr"] and hparams["algo"] == run.algo
    assert read_back(run_folder(logdir, registry, done))[1]["hidden"] == "[64, 64]"

    write_points(registry, live, 0, range(3, 6), 2048)  # the run goes on
    registry.update_progress(live, frames=5 * 2048)
    again = igx("export", "tensorboard", str(logdir))
    assert again.exit_code == 0 and f"{3 * 3 + 3 * 3} new points" in again.stderr, again.output
    assert_same_points(read_back(run_folder(logdir, registry, live))[0], expected_series(registry, live))
    files = sorted(run_folder(logdir, registry, done).glob("events.out.tfevents.*"))
    assert len(files) == 1  # nothing new for the finished run: no new event file either
    assert "0 new points" in igx("export", "tensorboard", str(logdir)).stderr


@pytest.mark.timeout(120)
def test_follow_keeps_exporting_until_the_runs_end(homes, tmp_path):
    registry = homes.use("home")
    run_id = add_group(registry, env="example_1", algo="ppo", seeds=[0], points=2, status="running")[0]

    def train_on() -> None:  # another process's worker, as far as the export can tell
        with Registry(registry.url) as worker_side:
            for k in range(2, 5):
                time.sleep(0.4)
                write_points(worker_side, run_id, 0, [k], 2048)
                worker_side.update_progress(run_id, frames=k * 2048)
            worker_side.set_status(run_id, "finished")

    worker = threading.Thread(target=train_on)
    worker.start()
    try:
        result = igx("export", "tensorboard", str(tmp_path / "tb"), "--status", "running", "--follow", "--every", "0.1")
    finally:
        worker.join()
    assert result.exit_code == 0, result.output
    assert registry.get(run_id).status == "finished"
    scalars = read_back(run_folder(tmp_path / "tb", registry, run_id))[0]
    assert_same_points(scalars, expected_series(registry, run_id))  # its last points too, though no longer `running`
    assert result.stderr.count("exported 1 runs") >= 2


def test_refusals_are_one_line(homes, tmp_path, monkeypatch):
    registry = homes.use("home")
    run_id = add_group(registry, env="example_1", algo="ppo", seeds=[0])[0]
    foreign = run_folder(tmp_path / "tb", registry, run_id)
    foreign.mkdir(parents=True)
    (foreign / "events.out.tfevents.1.other").write_bytes(b"")
    refused = igx("export", "tensorboard", str(tmp_path / "tb"))
    assert refused.exit_code == 2 and "that igx did not record writing" in refused.stderr
    assert igx("export", "tensorboard", str(tmp_path / "t2"), "--every", "0").exit_code == 2
    for module in [name for name in sys.modules if name.split(".")[0] == "tensorboard"]:
        monkeypatch.delitem(sys.modules, module)
    monkeypatch.setitem(sys.modules, "tensorboard", None)  # as if it were not installed
    missing = igx("export", "tensorboard", str(tmp_path / "t3"))
    assert missing.exit_code == 2 and 'pip install "igx[tensorboard]"' in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1 and not (tmp_path / "t3").exists()
