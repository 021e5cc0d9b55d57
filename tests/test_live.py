"""Live views: a run's TensorBoard scalars, read back and compared with its metrics.parquet."""

import pandas as pd
import pytest

from agents import schema
from agents.config import run_id
from agents.live import TAGS, TENSORBOARD
from agents.train import train
from stops import StopAfter
import tiny_run

event_accumulator = pytest.importorskip(
    "tensorboard.backend.event_processing.event_accumulator", reason="the tensorboard extra is not installed"
)


def scalars(log_dir) -> dict[str, dict[int, float]]:
    """{tag: {step: value}} of every events file in log_dir (the last value of a step wins, as
    TensorBoard shows it after a purge)."""
    acc = event_accumulator.EventAccumulator(str(log_dir), size_guidance={event_accumulator.SCALARS: 0})
    acc.Reload()
    return {tag: {e.step: e.value for e in acc.Scalars(tag)} for tag in acc.Tags()["scalars"]}


def expected(run_dir) -> dict[str, dict[int, float]]:
    m = pd.read_parquet(run_dir / schema.METRICS)
    return {
        tag: {int(s): float(v) for s, v in zip(m["env_steps"], m[column]) if pd.notna(v)}
        for column, tag in TAGS.items()
        if m[column].notna().any()
    }


def test_tensorboard_scalars_equal_the_metrics_file(tmp_path):
    run_dir = tmp_path / "run"
    train(tiny_run.config(algorithm="oac", epochs=6, tensorboard=True), run_dir, progress=False, label="delta=1,seed=0")
    (log_dir,) = (run_dir / TENSORBOARD).iterdir()
    assert log_dir.name == "delta=1,seed=0"  # TensorBoard's name for the run: its label
    got, want = scalars(log_dir), expected(run_dir)
    assert set(want) >= {"return/train", "return/eval", "loss/critic", "exploration/kl", "sac/temperature"}
    assert set(got) == set(want)
    for tag in want:
        assert got[tag] == pytest.approx(want[tag], rel=1e-6), tag  # float32 in the events


class CrashAfter(StopAfter):
    """A run that dies after `epochs` epochs (its files past the last checkpoint left behind)."""

    @property
    def requested(self) -> bool:
        if super().requested:
            raise RuntimeError("the machine went down")
        return False


def test_a_continued_run_purges_the_events_past_its_checkpoint(tmp_path):
    run_dir = tmp_path / "run"
    cfg = tiny_run.config(epochs=8, checkpoint_interval=2, tensorboard=True)
    with pytest.raises(RuntimeError, match="went down"):
        train(cfg, run_dir, progress=False, stop=CrashAfter(5))  # events of epochs 1-5, checkpoint at 4
    train(cfg, run_dir, progress=False)  # continues from epoch 4
    acc = event_accumulator.EventAccumulator(str(run_dir / TENSORBOARD / "run"))
    acc.Reload()
    steps = [e.step for e in acc.Scalars("loss/critic")]
    assert steps == sorted(set(steps))  # epoch 5's first events purged: every step once, in order
    assert scalars(run_dir / TENSORBOARD / "run")["loss/critic"] == pytest.approx(expected(run_dir)["loss/critic"])


def test_a_run_without_the_option_writes_no_events(tmp_path):
    train(tiny_run.config(epochs=2), tmp_path / "run", progress=False)
    assert not (tmp_path / "run" / TENSORBOARD).exists()


def test_wandb_logs_every_row_in_one_run_named_by_the_run_id(tmp_path, monkeypatch):
    """Offline W&B (no account): what the real Run.log receives equals metrics.parquet,
    and a run continued from its checkpoint resumes the same W&B run (its id)."""
    wandb = pytest.importorskip("wandb", reason="the wandb extra is not installed")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    logged = []
    real_log = wandb.sdk.wandb_run.Run.log

    def spy(self, data, step=None, **kw):
        logged.append((self.id, step, dict(data)))
        return real_log(self, data, step=step, **kw)

    monkeypatch.setattr(wandb.sdk.wandb_run.Run, "log", spy)
    run_dir = tmp_path / "run"
    cfg = tiny_run.config(epochs=6, checkpoint_interval=2, wandb_project="ngoac-test")
    train(cfg, run_dir, progress=False, stop=StopAfter(3))
    train(cfg, run_dir, progress=False)
    assert {wandb_id for wandb_id, _, _ in logged} == {run_id(cfg)}
    offline = sorted((run_dir / "wandb").glob("offline-run-*"))
    assert len(offline) == 2 and all(f"-{run_id(cfg)}" in p.name for p in offline)  # one W&B run, resumed
    last = {}
    for _, step, data in logged:  # the last logged value of each step, as a resumed W&B run keeps it
        for tag, value in data.items():
            last.setdefault(tag, {})[step] = value
    want = expected(run_dir)
    assert set(last) == set(want)
    for tag in want:
        assert last[tag] == pytest.approx(want[tag]), tag


def test_a_sweeps_runs_are_named_by_their_varying_fields(tmp_path):
    from launcher import load_sweep, run

    path = tmp_path / "named.toml"
    base = tiny_run.base_toml(epochs=2, eval_interval=2, tensorboard=True)
    path.write_text(f'name = "named"\n[base]\n{base}[grid]\nalgorithm = ["oac", "ngoac"]\ndelta = [0.5]\nseeds = 1\n')
    s = load_sweep(path)
    assert run(s, "local", workers=1, results=tmp_path, progress=False).local.finished
    names = sorted(p.name for p in (tmp_path / "named").glob(f"*/{TENSORBOARD}/*"))
    assert names == ["algorithm=ngoac", "algorithm=oac"]  # what varies; delta and seed are one value each
