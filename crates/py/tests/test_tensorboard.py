"""rpsa.train(tensorboard_log=True): the run's records as TensorBoard event
files, read back with TensorBoard's own readers."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from tensorboard.backend.event_processing import event_accumulator, event_file_loader

import rpsa

# rpsa-rl logs every kind of key (charts/, es/, losses/, eval/, select/, time/).
SMALL = {
    "eval": {"every_steps": 1000, "episodes": 2, "select_episodes": 1},
    "threads": 1,
    "checkpoint_every_steps": 1000,
    "sac": {"hidden": [16, 16], "batch_size": 32, "learning_starts": 200},
    "es.r1es.lambda": 4,
}
LOGS = ["eval.jsonl", "metrics.jsonl", "timing.jsonl"]


def event_files(run_dir):
    folder = os.path.join(run_dir, "tensorboard")
    return sorted(os.path.join(folder, f) for f in os.listdir(folder))


def read_back(run_dir):
    """tag -> [(step, value)] as TensorBoard's EventAccumulator reads them
    (every event kept, nothing purged)."""
    acc = event_accumulator.EventAccumulator(
        os.path.join(run_dir, "tensorboard"),
        size_guidance={event_accumulator.SCALARS: 0},
        purge_orphaned_data=False,
    )
    acc.Reload()
    return {
        tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]
    }


def from_logs(run_dir):
    """What the event files should hold: every record's keys but `step`, at
    its step, as 32-bit floats; null values left out."""
    want = {}
    for log in LOGS:
        with open(os.path.join(run_dir, log)) as f:
            for line in f:
                rec = json.loads(line)
                for k, v in rec.items():
                    if k != "step" and v is not None:
                        want.setdefault(k, []).append((int(rec["step"]), float(np.float32(v))))
    return want


def no_time(series):
    return {k: v for k, v in series.items() if not k.startswith("time/")}


def train(out, **kw):
    return rpsa.train(algo="rpsa-rl", env="Pendulum-v1", steps=3000, seed=5, out=out,
                      config=SMALL, verbose=False, tensorboard_log=True, **kw)


def test_event_files_hold_the_logs_and_a_resume_shows_each_record_once(tmp_path):
    full = train(tmp_path / "full")
    files = event_files(full.dir)
    assert len(files) == 1 and os.path.basename(files[0]).startswith("events.out.tfevents.")
    got = read_back(full.dir)
    want = from_logs(full.dir)
    assert got == want
    for tag in ["eval/return", "charts/best_return", "charts/sac_return", "es/sigma",
                "es/lambda", "losses/critic", "losses/actor", "time/wall_s", "select/sac"]:
        assert tag in got, sorted(got)
    # The grid (the last generation may pass the budget and a grid point).
    grid = [s for s, _ in got["eval/return"]]
    assert grid[:4] == [0, 1000, 2000, 3000] and all(s % 1000 == 0 for s in grid)
    assert rpsa.load_run(full.dir, as_frame=False).config["log"] == {"tensorboard": True}

    # The raw file: the file-version event, then one event per record with a
    # wall time.
    events = list(event_file_loader.EventFileLoader(files[0]).Load())
    assert events[0].file_version == "brain.Event:2"
    records = sum(1 for log in LOGS for _ in open(os.path.join(full.dir, log)))
    assert len(events) == 1 + records
    walls = [e.wall_time for e in events]
    assert walls == sorted(walls) and walls[0] > 1.6e9

    # Stopped after a generation past step 1500 (a checkpoint off the grid),
    # then resumed: the same values, each once.
    def stop_at_1500(report):
        if report["total_steps"] >= 1500:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        train(tmp_path / "cut", progress=stop_at_1500)
    cut = str(tmp_path / "cut")
    assert 1500 <= max(s for s, _ in read_back(cut)["charts/best_return"]) < 3000
    rpsa.resume(cut, verbose=False)
    assert len(event_files(cut)) == 1
    resumed = read_back(cut)
    assert resumed == from_logs(cut)
    assert no_time(resumed) == no_time(got)
    assert [s for s, _ in resumed["eval/return"]] == grid


def test_off_by_default_and_bad_values_are_named(tmp_path):
    r = rpsa.train(algo="r1es", env="Pendulum-v1", steps=1000, seed=1, out=tmp_path / "off",
                   config={"eval": {"every_steps": 1000, "episodes": 1}}, verbose=False)
    assert not os.path.exists(os.path.join(r.dir, "tensorboard"))
    with open(os.path.join(r.dir, "config.toml")) as f:
        assert "[log]" not in f.read()
    with pytest.raises(TypeError, match="tensorboard_log"):
        rpsa.train(algo="r1es", steps=1000, out=tmp_path / "p", tensorboard_log="tb/")
    with pytest.raises(ValueError, match="tensorbord"):
        rpsa.train(algo="r1es", steps=1000, out=tmp_path / "k",
                   config={"log": {"tensorbord": True}})
