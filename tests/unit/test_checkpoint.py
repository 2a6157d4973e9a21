"""Checkpoints of the DDPG + HER learner: atomic files, safe loading and exact resume."""

from __future__ import annotations

import os
import pickle
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from grasp_interface.contract import BASE_FRAME
from grasp_learner.agent_file import OBSERVATION_FRAME, load_agent
from grasp_learner.callbacks import Checkpoints
from grasp_learner.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from grasp_learner.her import EpisodeBatch
from grasp_learner.run_dir import AGENT_FILE, CHECKPOINT_FILE
from grasp_learner.trainer import Trainer
from grasp_learner.trainer_checkpoint import CHECKPOINT_VERSION
from grasp_learner.vec_env import InProcessVecEnv
from tests.unit.test_learner_core import PointGoalEnv, PointSpec, small_config, sparse_reward

# --- checkpoint files ---------------------------------------------------------------------


def test_round_trip_keeps_tensors_and_plain_data(tmp_path: Path) -> None:
    state = {
        "weights": torch.randn(3, 4),
        "counts": torch.arange(5, dtype=torch.int64),
        "nested": {"list": [1, 2.5, "three", None], "tuple": (1, 2)},
        "rng": np.random.default_rng(3).bit_generator.state,
    }
    path = tmp_path / "state.pt"
    save_checkpoint(path, state)
    loaded = load_checkpoint(path)
    assert torch.equal(loaded["weights"], state["weights"])
    assert torch.equal(loaded["counts"], state["counts"])
    assert loaded["nested"] == state["nested"]
    assert loaded["rng"] == state["rng"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.pt"]  # no temp file left


def test_save_replaces_previous_checkpoint(tmp_path: Path) -> None:
    path = tmp_path / "state.pt"
    save_checkpoint(path, {"value": 1})
    save_checkpoint(path, {"value": 2})
    assert load_checkpoint(path) == {"value": 2}


class Payload:
    """A class instance, which a weights-only load must refuse to rebuild."""


def test_load_refuses_pickled_objects(tmp_path: Path) -> None:
    path = tmp_path / "code.pt"
    torch.save({"object": Payload()}, path)
    with pytest.raises(CheckpointError, match="unreadable") as error:
        load_checkpoint(path)
    assert error.value.path == path


def test_missing_file_raises_with_path(tmp_path: Path) -> None:
    path = tmp_path / "absent.pt"
    with pytest.raises(CheckpointError, match="no such file") as error:
        load_checkpoint(path)
    assert str(path) in str(error.value)


def test_truncated_file_raises_with_path(tmp_path: Path) -> None:
    path = tmp_path / "state.pt"
    save_checkpoint(path, {"weights": torch.randn(1000)})
    data = path.read_bytes()
    for length in (0, 10, len(data) // 2, len(data) - 1):
        path.write_bytes(data[:length])
        with pytest.raises(CheckpointError) as error:
            load_checkpoint(path)
        assert str(path) in str(error.value)


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_foreign_files_raise_with_path(tmp_path: Path) -> None:
    text = tmp_path / "notes.pt"
    text.write_text("not a checkpoint\n")
    raw_pickle = tmp_path / "pickle.pt"
    raw_pickle.write_bytes(pickle.dumps({"a": 1}))
    not_a_dict = tmp_path / "tensor.pt"
    torch.save(torch.zeros(3), not_a_dict)
    for path in (text, raw_pickle, not_a_dict):
        with pytest.raises(CheckpointError) as error:
            load_checkpoint(path)
        assert str(path) in str(error.value)


WRITER = textwrap.dedent(
    """
    import sys
    from pathlib import Path

    import torch

    from grasp_learner.checkpoint import save_checkpoint

    path = Path(sys.argv[1])
    start = int(sys.argv[2])
    print("ready", flush=True)
    for counter in range(start, start + 10_000):
        payload = torch.full((4_000_000,), float(counter))  # 16 MB
        save_checkpoint(path, {"counter": counter, "payload": payload})
    """
)


def test_kill_during_saves_leaves_a_complete_checkpoint(tmp_path: Path) -> None:
    """SIGKILL a process that saves in a loop: the file is always the last complete save."""
    path = tmp_path / "checkpoint.pt"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    moments = random.Random(0)
    last_counter = -1
    for kill in range(6):
        start = 1000 * (kill + 1)
        writer = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(path), str(start)],
            stdout=subprocess.PIPE,
            env=env,
        )
        assert writer.stdout is not None and writer.stdout.readline().strip() == b"ready"
        time.sleep(moments.uniform(0.0, 0.6))
        writer.send_signal(signal.SIGKILL)
        writer.wait()
        if not path.exists():
            assert last_counter == -1  # killed before its first save ever completed
            continue
        state = load_checkpoint(path)
        counter = state["counter"]
        assert counter >= last_counter
        assert state["payload"].shape == (4_000_000,)
        assert torch.all(state["payload"] == float(counter))
        last_counter = counter
    assert last_counter >= 0, "no save completed before the kills"
    # Temporary files of killed writers stay behind, never under the final name.
    leftovers = [p for p in tmp_path.iterdir() if p != path]
    assert leftovers, "no kill hit a save in progress"
    assert all(p.name.startswith("checkpoint.tmp-") for p in leftovers)
    save_checkpoint(path, {"counter": -5})
    assert load_checkpoint(path) == {"counter": -5}


# --- trainer resume -----------------------------------------------------------------------


def resume_config(**overrides: Any) -> Any:
    values = {
        "n_epochs": 4,
        "n_cycles": 2,
        "n_batches": 3,
        "n_test_rollouts": 3,
        "success_target": None,
        "seed": 7,
    }
    return small_config(**{**values, **overrides})


def comparable(history: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [
        {k: v for k, v in r.items() if k not in ("wall_time", "env_steps_per_s")} for r in history
    ]


def make_trainer(config: Any, **kwargs: Any) -> Trainer:
    return Trainer(InProcessVecEnv(PointGoalEnv, config.n_workers), config, sparse_reward, **kwargs)


@pytest.mark.parametrize(
    ("n_workers", "buffer_size", "overlap_updates"),
    [
        (1, 10_000, False),  # the buffer never fills
        (2, 6 * PointSpec.max_episode_steps, False),  # 6 slots, 16 episodes: wrapped at the save
        (2, 10_000, True),  # updates in a second thread, during the rollouts
    ],
)
def test_resume_reproduces_the_uninterrupted_run(
    tmp_path: Path, n_workers: int, buffer_size: int, overlap_updates: bool
) -> None:
    sizes = {"n_workers": n_workers, "buffer_size": buffer_size, "overlap_updates": overlap_updates}
    config = resume_config(**sizes)
    straight = make_trainer(config).run()
    assert [r["epoch"] for r in straight] == [1, 2, 3, 4]

    first = make_trainer(resume_config(**sizes, n_epochs=2))
    first.callbacks.append(Checkpoints(tmp_path))
    first_history = first.run()
    assert comparable(first_history) == comparable(straight[:2])
    assert {p.name for p in tmp_path.iterdir()} == {CHECKPOINT_FILE, AGENT_FILE}

    records: list[dict[str, Any]] = []
    resumed = make_trainer(config, log=records.append, checkpoint_dir=tmp_path)
    resumed.resume(tmp_path / CHECKPOINT_FILE)
    assert resumed.epoch == 2 and resumed.env_steps == straight[1]["env_steps"]
    history = resumed.run()
    assert [r["epoch"] for r in records] == [3, 4]
    assert comparable(history) == comparable(straight)
    assert history[:2] == first_history  # restored records, wall times included
    assert records[0]["wall_time"] > first_history[-1]["wall_time"]
    assert load_checkpoint(tmp_path / CHECKPOINT_FILE)["counters"]["epoch"] == 4


def recorded_episodes(count: int, seed: int) -> EpisodeBatch:
    """Episodes as a bag warm start brings them: complete, of the point task's shape."""
    horizon, rng = PointSpec.max_episode_steps, np.random.default_rng(seed)
    return EpisodeBatch(
        obs=rng.uniform(-1, 1, (count, horizon + 1, 2)).astype(np.float32),
        ag=rng.uniform(-1, 1, (count, horizon + 1, 2)).astype(np.float32),
        g=rng.uniform(-1, 1, (count, horizon, 2)).astype(np.float32),
        actions=rng.uniform(-1, 1, (count, horizon, 2)).astype(np.float32),
    )


def test_resume_after_a_warm_start_reproduces_the_uninterrupted_run(tmp_path: Path) -> None:
    # 6 slots; 3 prefilled episodes, which env_steps does not count, then 8 per epoch: the ring
    # has wrapped at the save, and its write position is not env_steps // T.
    sizes = {"n_workers": 2, "buffer_size": 6 * PointSpec.max_episode_steps}
    prefill = recorded_episodes(3, seed=11)
    straight = make_trainer(resume_config(**sizes))
    straight.prefill(prefill, updates=4)
    straight_history = straight.run()

    first = make_trainer(resume_config(**sizes, n_epochs=2), checkpoint_dir=tmp_path)
    first.prefill(prefill, updates=4)
    first.run()
    assert first.buffer.n_episodes == 6 and first.env_steps // PointSpec.max_episode_steps == 16

    resumed = make_trainer(resume_config(**sizes), checkpoint_dir=tmp_path)
    resumed.resume(tmp_path / CHECKPOINT_FILE)  # as train --resume: no second prefill
    history = resumed.run()
    assert comparable(history) == comparable(straight_history)
    for name, array in straight.buffer.state_dict().items():
        np.testing.assert_array_equal(resumed.buffer.state_dict()[name], array, err_msg=name)
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(
        straight.buffer.sample(64, np.random.default_rng(5)).obs,
        resumed.buffer.sample(64, np.random.default_rng(5)).obs,
    )
    obs = rng.normal(size=(5, 2))
    np.testing.assert_array_equal(
        straight.agent.act(obs, obs, True, np.random.default_rng(0)),
        resumed.agent.act(obs, obs, True, np.random.default_rng(0)),
    )


def test_agent_file_loads_into_an_agent(tmp_path: Path) -> None:
    config = resume_config(n_epochs=1)
    trainer = make_trainer(config, checkpoint_dir=tmp_path)
    trainer.run()
    fresh = make_trainer(resume_config(n_epochs=1, seed=99))
    fresh.agent.load_state_dict(load_agent(tmp_path / AGENT_FILE))
    obs = np.random.default_rng(0).normal(size=(5, 2))
    np.testing.assert_array_equal(
        trainer.agent.act(obs, obs, True, np.random.default_rng(0)),
        fresh.agent.act(obs, obs, True, np.random.default_rng(0)),
    )


def test_buffer_policy_none_resumes_with_an_empty_buffer(tmp_path: Path) -> None:
    config = resume_config(n_epochs=1)
    make_trainer(config, checkpoint_dir=tmp_path, buffer_policy="none").run()
    state = load_checkpoint(tmp_path / CHECKPOINT_FILE)
    assert state["buffer_policy"] == "none" and state["buffer"] is None

    full_dir = tmp_path / "full"
    make_trainer(config, checkpoint_dir=full_dir).run()
    assert (full_dir / CHECKPOINT_FILE).stat().st_size > (tmp_path / CHECKPOINT_FILE).stat().st_size

    resumed = make_trainer(resume_config(n_epochs=2))
    resumed.resume(tmp_path / CHECKPOINT_FILE)
    assert resumed.buffer.n_episodes == 0 and resumed.epoch == 1
    history = resumed.run()
    assert [r["epoch"] for r in history] == [1, 2]
    assert resumed.buffer.n_episodes == config.n_cycles * config.n_rollouts_per_cycle


def test_resume_after_the_success_target_does_not_train(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    trainer = make_trainer(resume_config(n_epochs=1), checkpoint_dir=tmp_path)
    monkeypatch.setattr(trainer, "_test", lambda: (1.0, 0.0))
    [record] = trainer.run()
    resumed = make_trainer(resume_config(n_epochs=3, success_target=1.0))
    resumed.resume(tmp_path / CHECKPOINT_FILE)
    assert resumed.run() == [record]
    assert resumed.updates == record["updates"] and resumed.epoch == 1


def test_resume_rejects_foreign_and_mismatched_checkpoints(tmp_path: Path) -> None:
    make_trainer(resume_config(n_epochs=1), checkpoint_dir=tmp_path).run()
    with pytest.raises(CheckpointError, match="not a trainer checkpoint") as error:
        make_trainer(resume_config()).resume(tmp_path / AGENT_FILE)
    assert str(tmp_path / AGENT_FILE) in str(error.value)
    with pytest.raises(CheckpointError, match="batch_size"):
        make_trainer(resume_config(batch_size=16)).resume(tmp_path / CHECKPOINT_FILE)
    with pytest.raises(CheckpointError, match="no such file"):
        make_trainer(resume_config()).resume(tmp_path / "missing.pt")


def test_agent_and_checkpoint_record_the_observation_frame(tmp_path: Path) -> None:
    make_trainer(resume_config(n_epochs=1), checkpoint_dir=tmp_path).run()
    assert OBSERVATION_FRAME == BASE_FRAME == "panda_link0"
    for name in (AGENT_FILE, CHECKPOINT_FILE):
        assert load_checkpoint(tmp_path / name)["observation_frame"] == "panda_link0"


def test_agents_from_the_old_table_centred_frame_are_refused(tmp_path: Path) -> None:
    trainer = make_trainer(resume_config(n_epochs=1), checkpoint_dir=tmp_path)
    trainer.run()
    # agent.pt as it was saved before frames were recorded: the bare agent state.
    old_agent = tmp_path / "old-agent.pt"
    save_checkpoint(old_agent, trainer.agent.state_dict())
    with pytest.raises(CheckpointError, match="old table-centred world frame.*retrain it") as error:
        load_agent(old_agent)
    assert str(old_agent) in str(error.value) and "panda_link0" in str(error.value)
    # A trainer checkpoint without a frame (version 1 had none) fails the same way on resume,
    # before anything is restored.
    state = load_checkpoint(tmp_path / CHECKPOINT_FILE)
    for version in (1, CHECKPOINT_VERSION):
        old_checkpoint = tmp_path / f"old-checkpoint-{version}.pt"
        old_state = {k: v for k, v in state.items() if k != "observation_frame"}
        save_checkpoint(old_checkpoint, {**old_state, "version": version})
        with pytest.raises(CheckpointError, match="old table-centred world frame.*retrain it"):
            make_trainer(resume_config()).resume(old_checkpoint)
    # Another frame is named.
    save_checkpoint(tmp_path / "other.pt", {**state, "observation_frame": "world"})
    with pytest.raises(CheckpointError, match="frame 'world', not 'panda_link0'; retrain it"):
        make_trainer(resume_config()).resume(tmp_path / "other.pt")
    # Not an agent file at all: said so, not blamed on the frame.
    with pytest.raises(CheckpointError, match="not an agent file"):
        load_agent(tmp_path / CHECKPOINT_FILE)


def test_resume_refuses_another_checkpoint_version(tmp_path: Path) -> None:
    make_trainer(resume_config(n_epochs=1), checkpoint_dir=tmp_path).run()
    state = load_checkpoint(tmp_path / CHECKPOINT_FILE)
    save_checkpoint(tmp_path / "next.pt", {**state, "version": CHECKPOINT_VERSION + 1})
    with pytest.raises(CheckpointError, match="start a new run"):
        make_trainer(resume_config()).resume(tmp_path / "next.pt")


def test_a_checkpoint_from_before_demonstrations_resumes(tmp_path: Path) -> None:
    make_trainer(resume_config(n_epochs=1), checkpoint_dir=tmp_path).run()
    state = load_checkpoint(tmp_path / CHECKPOINT_FILE)
    assert state["version"] == CHECKPOINT_VERSION == 3 and state["demo_buffer"] is None
    # Version 2 had neither the demonstration buffer nor the fields that configure it.
    added = ("demo_batch_size", "bc_weight", "q_filter")
    old = {name: value for name, value in state.items() if name != "demo_buffer"}
    old["config"] = {name: value for name, value in state["config"].items() if name not in added}
    save_checkpoint(tmp_path / "v2.pt", {**old, "version": 2})
    histories = []
    for path in (tmp_path / CHECKPOINT_FILE, tmp_path / "v2.pt"):
        resumed = make_trainer(resume_config(n_epochs=2))
        resumed.resume(path)
        assert resumed.epoch == 1 and resumed.demo_buffer is None
        histories.append(comparable(resumed.run()))
    assert histories[0] == histories[1]
    # The added fields count as their defaults, and another value is another config.
    with pytest.raises(CheckpointError, match="bc_weight: saved 1000.0, now 5.0"):
        make_trainer(resume_config(bc_weight=5.0)).resume(tmp_path / "v2.pt")


def test_unknown_buffer_policy_is_rejected() -> None:
    with pytest.raises(ValueError, match="buffer_policy"):
        make_trainer(resume_config(), buffer_policy="some")
