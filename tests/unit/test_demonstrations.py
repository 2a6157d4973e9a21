"""Learning from demonstration bags (Nair et al. 2018): the demonstration buffer, the
behaviour-cloning term with its Q-filter, and what stays as it was without demonstrations."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from rclpy.serialization import serialize_message

from grasp_bag import BagWriter, EpisodeInfo
from grasp_bag.episodes import topic_of
from grasp_interface.episodes import concatenate_episodes
from grasp_interface.spec import TaskSpec
from grasp_learner.checkpoint import load_checkpoint
from grasp_learner.config import DDPGHERConfig, make_config, validate
from grasp_learner.ddpg import DDPGAgent
from grasp_learner.her import EpisodeBatch, TransitionBatch
from grasp_learner.run_dir import CHECKPOINT_FILE
from grasp_learner.train_node import load_demonstrations
from grasp_learner.trainer import Trainer
from grasp_learner.trainer_checkpoint import CHECKPOINT_VERSION
from grasp_learner.vec_env import InProcessVecEnv
from grasp_msgs.msg import ArmCommand, GoalObservation
from tests.unit.test_checkpoint import comparable, resume_config
from tests.unit.test_learner_core import (
    PointGoalEnv,
    PointSpec,
    random_batch,
    small_config,
    sparse_reward,
)

HORIZON = PointSpec.max_episode_steps
# The point task as a bag's episodes are checked against: same dimensions and length.
SPEC = TaskSpec(
    task="reach", reward_type="sparse", observation_dim=2, goal_dim=2, action_dim=2,
    max_episode_steps=HORIZON,
)  # fmt: skip


def demo_episode(index: int, succeeds: bool = False) -> EpisodeBatch:
    """One episode whose arrays say where they come from.

    ``obs[t] = (index, t)``; the achieved goals are a unit apart, ``ag[t] = (100 index + t, 0)``
    (so any two differ by more than the success radius); the desired goal is never achieved,
    or, if ``succeeds``, is the last achieved goal.
    """
    steps = np.arange(HORIZON + 1, dtype=np.float32)
    ag = np.stack([100.0 * index + steps, np.zeros_like(steps)], axis=-1)[None]
    goal = ag[0, -1] if succeeds else np.array([-50.0 - index, 7.0], dtype=np.float32)
    return EpisodeBatch(
        obs=np.stack([np.full_like(steps, index), steps], axis=-1)[None],
        ag=ag,
        g=np.tile(goal[None, None], (1, HORIZON, 1)),
        actions=np.tile(np.array([[[0.5, -0.25 * (index % 3)]]], np.float32), (1, HORIZON, 1)),
    )


def write_demo_bag(
    path: Path, indices: list[int], phase: str = "train", successful: tuple[int, ...] = ()
) -> None:
    """Records episodes the way a sim node and a demonstrator put them on the wire; those of
    ``successful`` reach their goal."""
    with BagWriter(
        path, manifest={"task": "reach", "observation_frame": SPEC.goal_frame_id}
    ) as bag:
        obs_topic, cmd_topic = topic_of("env0", "observation"), topic_of("env0", "command")
        bag.add_topic(obs_topic, "grasp_msgs/msg/GoalObservation")
        bag.add_topic(cmd_topic, "grasp_msgs/msg/ArmCommand")
        time_ns = 1_000_000
        for number, index in enumerate(indices):
            arrays, start = demo_episode(index, index in successful), time_ns
            for step in range(HORIZON + 1):
                if step:
                    command = ArmCommand(seq=step, values=arrays.actions[0, step - 1].tolist())
                    bag.write(cmd_topic, serialize_message(command), time_ns)
                    time_ns += 1000
                observation = GoalObservation(
                    episode=number,
                    step=step,
                    command_seq=step,
                    observation=arrays.obs[0, step].tolist(),
                    achieved_goal=arrays.ag[0, step].tolist(),
                    desired_goal=arrays.g[0, min(step, HORIZON - 1)].tolist(),
                    truncated=step == HORIZON,
                )
                bag.write(obs_topic, serialize_message(observation), time_ns)
                time_ns += 1000
            bag.add_episode(
                EpisodeInfo(
                    env_namespace="env0", episode=number, phase=phase, task="reach",
                    seed=number, start_ns=start, end_ns=time_ns, steps=HORIZON,
                )
            )  # fmt: skip
            time_ns += 1_000_000


def demos_of(indices: list[int]) -> EpisodeBatch:
    parts = [demo_episode(index) for index in indices]
    return concatenate_episodes(parts)


def make_trainer(config: DDPGHERConfig, **kwargs: Any) -> Trainer:
    return Trainer(InProcessVecEnv(PointGoalEnv, config.n_workers), config, sparse_reward, **kwargs)


# --- from bags into the demonstration buffer -----------------------------------------------


def test_demonstrations_go_from_bags_into_a_buffer_of_their_own(tmp_path: Path) -> None:
    write_demo_bag(tmp_path / "a", [0, 1, 2])
    write_demo_bag(tmp_path / "b", [3, 4], phase="eval")  # a learner's test episodes
    episodes, loaded = load_demonstrations([tmp_path / "a", tmp_path / "b"], SPEC)
    assert loaded == [
        {"path": str((tmp_path / "a").resolve()), "episodes": 3},
        {"path": str((tmp_path / "b").resolve()), "episodes": 2},
    ]
    for name in EpisodeBatch._fields:
        np.testing.assert_array_equal(
            getattr(episodes, name), getattr(demos_of([0, 1, 2, 3, 4]), name)
        )

    config = small_config()
    trainer = make_trainer(config)
    trainer.load_demonstrations(episodes)
    assert trainer.demo_buffer is not None and trainer.demo_buffer.n_episodes == 5
    assert trainer.demo_buffer.capacity == 5  # exactly the demonstrations, nothing to overwrite
    assert trainer.buffer.n_episodes == 0  # the replay buffer is not where they go
    # the normalisers saw as many relabelled samples as the demonstrations hold transitions
    assert trainer.agent.obs_normalizer.count == trainer.agent.goal_normalizer.count == 5 * HORIZON
    with pytest.raises(ValueError, match="already loaded"):
        trainer.load_demonstrations(episodes)

    # HER relabelling applies to demonstrations: a relabelled goal is an achieved goal later in
    # the same episode, and every reward is the task's for the goal the sample ends up with.
    batch = trainer.demo_buffer.sample(4000, np.random.default_rng(0))
    index, t = batch.obs[:, 0].astype(int), batch.obs[:, 1].astype(int)
    np.testing.assert_array_equal(batch.next_obs[:, 0], index)  # one episode per transition
    np.testing.assert_array_equal(batch.next_ag[:, 0], 100 * index + t + 1)
    np.testing.assert_array_equal(batch.actions, episodes.actions[index, t])
    relabelled = batch.g[:, 1] == 0.0
    np.testing.assert_array_equal(
        batch.g[~relabelled], [[-50.0 - i, 7.0] for i in index[~relabelled]]
    )
    future = batch.g[relabelled, 0] - 100 * index[relabelled]
    assert np.all(future >= t[relabelled] + 1) and np.all(future <= HORIZON)
    assert set(np.unique(future - t[relabelled])) == set(range(1, HORIZON + 1))
    assert relabelled.mean() == pytest.approx(config.future_p, abs=0.03)
    np.testing.assert_array_equal(batch.rewards, sparse_reward(batch.next_ag, batch.g, {}))
    assert set(np.unique(batch.rewards)) == {-1.0, 0.0}  # reached exactly when f == t + 1


def test_only_successful_demonstrations_are_kept_when_asked(tmp_path: Path) -> None:
    write_demo_bag(tmp_path / "a", [0, 1, 2, 3], successful=(1, 3))
    episodes, loaded = load_demonstrations([tmp_path / "a"], SPEC, success_only=True)
    assert loaded == [{"path": str((tmp_path / "a").resolve()), "episodes": 4, "successful": 2}]
    np.testing.assert_array_equal(episodes.obs[:, 0, 0], [1, 3])
    everything, _ = load_demonstrations([tmp_path / "a"], SPEC)
    assert everything.n_episodes == 4
    assert DDPGHERConfig().demo_success_only  # the default
    write_demo_bag(tmp_path / "b", [0, 2])
    with pytest.raises(ValueError, match="none of the 2 demonstration episode"):
        load_demonstrations([tmp_path / "b"], SPEC, success_only=True)


def test_a_bag_without_demonstrations_of_the_task_is_refused(tmp_path: Path) -> None:
    from grasp_bag import BagError

    write_demo_bag(tmp_path / "a", [0])
    with pytest.raises(BagError, match="no complete 'push' episode"):
        load_demonstrations([tmp_path / "a"], dataclasses.replace(SPEC, task="push"))
    with pytest.raises(ValueError, match="do not fit"):
        make_trainer(small_config()).load_demonstrations(demos_of([0]).select(np.s_[:, :3]))


# --- the behaviour-cloning term and the Q-filter -------------------------------------------


def make_agent(**overrides: Any) -> DDPGAgent:
    torch.manual_seed(0)
    return DDPGAgent(2, 2, 2, small_config(**overrides))


def with_actions(batch: TransitionBatch, actions: np.ndarray) -> TransitionBatch:
    return batch._replace(actions=np.asarray(actions, dtype=np.float32))


def parameters(agent: DDPGAgent) -> list[torch.Tensor]:
    return [p.detach().clone() for net in (agent.actor, agent.critic) for p in net.parameters()]


def assert_same_parameters(first: DDPGAgent, second: DDPGAgent) -> None:
    for a, b in zip(parameters(first), parameters(second), strict=True):
        assert torch.equal(a, b)


def test_the_critic_learns_the_executed_actions_and_cloning_imitates_the_labels() -> None:
    # DART demonstrations: the commands executed carry injected noise, the labels are the
    # expert's own actions. Labels that are the actor's own actions leave the actor as no BC term
    # would, however noisy the executed actions the critic learns from.
    rng = np.random.default_rng(5)
    batch, demos = random_batch(rng, 32), random_batch(rng, 16)
    probe = make_agent()
    joined = probe.inputs(
        np.concatenate([batch.obs, demos.obs]), np.concatenate([batch.g, demos.g])
    )
    with torch.no_grad():
        own = probe.actor(joined)[-16:].numpy()
    executed = rng.uniform(-1, 1, own.shape)
    labelled = make_agent(q_filter=False, bc_weight=1000.0)
    stats = labelled.update(batch, with_actions(demos, executed)._replace(expert_actions=own))
    assert stats["bc_loss"] == 0.0
    unweighted = make_agent(q_filter=False, bc_weight=0.0)
    unweighted.update(batch, with_actions(demos, executed))
    assert_same_parameters(labelled, unweighted)
    # Without labels the executed actions are imitated, and they differ from the actor's.
    unlabelled = make_agent(q_filter=False, bc_weight=1000.0)
    assert unlabelled.update(batch, with_actions(demos, executed))["bc_loss"] > 0.1


def test_the_demonstration_buffer_keeps_each_transitions_label() -> None:
    labelled = demo_episode(0)._replace(
        expert_actions=np.tile(np.array([[[-0.9, 0.9]]], np.float32), (1, HORIZON, 1))
    )
    trainer = make_trainer(small_config())
    buffer = trainer.new_buffer(n_episodes=3)
    buffer.store_episodes(demo_episode(1))  # stored before any label: its actions label it
    buffer.store_episodes(labelled)
    buffer.store_episodes(demo_episode(2))
    sample = buffer.sample(300, np.random.default_rng(0))
    index = sample.obs[:, 0]
    assert np.all(sample.expert_actions[index == 0] == np.float32([-0.9, 0.9]))
    unlabelled = index != 0
    np.testing.assert_array_equal(sample.expert_actions[unlabelled], sample.actions[unlabelled])
    assert np.all(sample.actions[index == 0] == [0.5, 0.0])  # executed: the episode's own
    restored = trainer.new_buffer(n_episodes=3)
    restored.load_state_dict(buffer.state_dict())
    np.testing.assert_array_equal(
        restored.state_dict()["expert_actions"], buffer.state_dict()["expert_actions"]
    )
    assert "expert_actions" not in trainer.new_buffer(n_episodes=1).state_dict()
    joined = concatenate_episodes([demo_episode(1), labelled])
    np.testing.assert_array_equal(joined.expert_actions[0], demo_episode(1).actions[0])
    np.testing.assert_array_equal(joined.expert_actions[1], labelled.expert_actions[0])


@pytest.mark.parametrize("q_filter", [True, False])
def test_bc_loss_is_zero_when_the_actor_reproduces_the_demonstrations(q_filter: bool) -> None:
    rng = np.random.default_rng(1)
    agent = make_agent(q_filter=q_filter)
    demos = random_batch(rng, 16)
    inputs = agent.inputs(demos.obs, demos.g)
    with torch.no_grad():
        own = agent.actor(inputs)
    loss, _ = agent.behaviour_cloning_loss(inputs, own, agent.actor(inputs))
    assert loss.item() == 0.0
    other = agent.behaviour_cloning_loss(inputs, own + 0.1, agent.actor(inputs))[0]
    assert other.item() > 0.0 or q_filter  # the filter may drop every shifted action

    # In an update: demonstrations that are the actor's own actions leave it as if there were
    # no BC term, whatever its weight; other actions do not.
    batch = random_batch(rng, 32)
    joined = agent.inputs(
        np.concatenate([batch.obs, demos.obs]), np.concatenate([batch.g, demos.g])
    )
    with torch.no_grad():
        reproduced = agent.actor(joined)[-16:].numpy()
    updated = {}
    for name, weight, actions in (
        ("reproduced", 1000.0, reproduced),
        ("unweighted", 0.0, reproduced),
        ("uniform", 1000.0, rng.uniform(-1, 1, reproduced.shape)),
    ):
        updated[name] = make_agent(q_filter=q_filter, bc_weight=weight)
        stats = updated[name].update(batch, with_actions(demos, actions))
        if name == "reproduced":
            assert stats["bc_loss"] == 0.0
    assert_same_parameters(updated["reproduced"], updated["unweighted"])
    assert any(
        not torch.equal(a, b)
        for a, b in zip(
            parameters(updated["uniform"]), parameters(updated["unweighted"]), strict=True
        )
    )


def action_critic(agent: DDPGAgent) -> None:
    """Makes the critic ``Q(s, g, u) = u[0] / max_u``: it values the first action component only."""
    net, in_dim = agent.critic.net, agent.critic.net[0].in_features - agent.action_dim
    with torch.no_grad():
        for layer in net:
            if isinstance(layer, torch.nn.Linear):
                layer.weight.zero_()
                layer.bias.zero_()
        net[0].weight[0, in_dim], net[0].weight[1, in_dim] = 1.0, -1.0  # relu(u0), relu(-u0)
        for layer in net[2:-1]:
            if isinstance(layer, torch.nn.Linear):
                layer.weight[0, 0], layer.weight[1, 1] = 1.0, 1.0
        net[-1].weight[0, 0], net[-1].weight[0, 1] = 1.0, -1.0


def still_actor(agent: DDPGAgent) -> None:
    """Makes the actor output 0 everywhere."""
    with torch.no_grad():
        agent.actor.net[-1].weight.zero_()
        agent.actor.net[-1].bias.zero_()


def test_q_filter_keeps_only_demonstrations_the_critic_values_above_the_actor() -> None:
    rng = np.random.default_rng(2)
    demos = with_actions(random_batch(rng, 2), [[-0.5, 0.3], [0.5, 0.3]])  # Q -0.5 and 0.5
    for q_filter, expected_keep, expected_loss in (
        (True, [False, True], (0.25 + 0.09) / 2),  # divided by all demonstration samples
        (False, [True, True], (0.34 + 0.34) / 2),
    ):
        agent = make_agent(q_filter=q_filter)
        action_critic(agent)
        still_actor(agent)
        inputs = agent.inputs(demos.obs, demos.g)
        policy = agent.actor(inputs)
        assert agent.critic(inputs, policy).tolist() == [0.0, 0.0]
        loss, keep = agent.behaviour_cloning_loss(inputs, torch.as_tensor(demos.actions), policy)
        assert keep.tolist() == expected_keep
        assert loss.item() == pytest.approx(expected_loss)
        loss.backward()  # the filter passes no gradient to the critic
        assert all(p.grad is None for p in agent.critic.parameters())

    # In an update: a dropped demonstration adds nothing to the actor's step, a kept one does.
    batch = random_batch(rng, 32)
    updated = {}
    for name, weight, demo in (
        ("dropped", 1000.0, with_actions(demos, [[-0.5, 0.3]] * 2)),
        ("unweighted", 0.0, with_actions(demos, [[-0.5, 0.3]] * 2)),
        ("kept", 1000.0, with_actions(demos, [[0.5, 0.3]] * 2)),
    ):
        agent = make_agent(critic_lr=1e-6, bc_weight=weight)  # keeps the order of Q-values
        action_critic(agent)
        still_actor(agent)
        stats = agent.update(batch, demo)
        assert stats["q_filter_kept"] == (1.0 if name == "kept" else 0.0)
        updated[name] = agent
    assert_same_parameters(updated["dropped"], updated["unweighted"])
    kept, unweighted = updated["kept"].actor, updated["unweighted"].actor
    assert not torch.equal(kept.net[-1].weight, unweighted.net[-1].weight)


# --- nothing changes without demonstrations ------------------------------------------------


def update_before_demonstrations(agent: DDPGAgent, batch: TransitionBatch) -> dict[str, float]:
    """``DDPGAgent.update`` as it was before demonstrations, line for line."""
    inputs = agent.inputs(batch.obs, batch.g)
    next_inputs = agent.inputs(batch.next_obs, batch.g)
    actions = torch.as_tensor(batch.actions, dtype=torch.float32)
    rewards = torch.as_tensor(batch.rewards, dtype=torch.float32)

    target = agent.td_target(next_inputs, rewards)
    critic_loss = torch.mean((agent.critic(inputs, actions) - target) ** 2)
    agent.critic_optim.zero_grad()
    critic_loss.backward()
    agent.critic_optim.step()

    policy_actions = agent.actor(inputs)
    q_policy = agent.critic(inputs, policy_actions)
    action_penalty = torch.mean((policy_actions / agent.config.max_u) ** 2)
    actor_loss = -q_policy.mean() + agent.config.action_l2 * action_penalty
    agent.actor_optim.zero_grad()
    actor_loss.backward()
    agent.actor_optim.step()
    return {
        "critic_loss": critic_loss.item(),
        "actor_loss": actor_loss.item(),
        "mean_q": q_policy.mean().item(),
    }


def test_without_demonstrations_the_update_is_the_one_before_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    current, before = make_agent(), make_agent()
    for agent in (current, before):
        agent.update_normalizers(np.random.default_rng(4).normal(size=(64, 2)), np.ones((64, 2)))
    for _ in range(5):
        batch = random_batch(rng)
        assert current.update(batch) == update_before_demonstrations(before, batch)
    assert_same_parameters(current, before)
    for optim in ("actor_optim", "critic_optim"):
        moments = [getattr(a, optim).state_dict()["state"] for a in (current, before)]
        for slot in moments[0]:
            for key in ("exp_avg", "exp_avg_sq"):
                assert torch.equal(moments[0][slot][key], moments[1][slot][key])


def test_without_demonstrations_the_demonstration_settings_change_nothing() -> None:
    runs = []
    for settings in ({}, {"demo_batch_size": 7, "bc_weight": 3.0, "q_filter": False}):
        trainer = make_trainer(resume_config(n_epochs=2, **settings))
        runs.append((comparable(trainer.run()), parameters(trainer.agent)))
    assert runs[0][0] == runs[1][0]
    assert set(runs[0][0][0]) == {
        "epoch", "test_success_rate", "train_success_rate", "mean_q", "critic_loss",
        "actor_loss", "env_steps", "updates",
    }  # fmt: skip
    for a, b in zip(runs[0][1], runs[1][1], strict=True):
        assert torch.equal(a, b)


# --- training and resuming with demonstrations ---------------------------------------------


@pytest.mark.parametrize("overlap_updates", [False, True])
def test_resume_with_a_demonstration_buffer_reproduces_the_uninterrupted_run(
    tmp_path: Path, overlap_updates: bool
) -> None:
    demos = demos_of([0, 1, 2])
    settings = {"overlap_updates": overlap_updates, "demo_batch_size": 16}
    straight = make_trainer(resume_config(**settings))
    straight.load_demonstrations(demos)
    straight_history = straight.run()
    assert all(
        0.0 <= r["q_filter_kept"] <= 1.0 and r["bc_loss"] >= 0.0 for r in straight_history[1:]
    )
    # rollouts never reach the demonstration buffer
    for name, array in straight.demo_buffer.state_dict().items():
        # (demonstrations of a rigid task: nothing was damaged)
        expected = {"n_episodes": 3, "next_slot": 0}.get(name, getattr(demos, name, None))
        if name == "damaged":
            expected = demos.damage_flags()
        np.testing.assert_array_equal(array, expected, err_msg=name)

    first = make_trainer(resume_config(**settings, n_epochs=2), checkpoint_dir=tmp_path)
    first.load_demonstrations(demos)
    first.run()
    state = load_checkpoint(tmp_path / CHECKPOINT_FILE)
    assert state["version"] == CHECKPOINT_VERSION and state["demo_buffer"]["obs"].shape[0] == 3

    resumed = make_trainer(resume_config(**settings), checkpoint_dir=tmp_path)
    resumed.resume(tmp_path / CHECKPOINT_FILE)  # as train --resume: the demos come from the file
    history = resumed.run()
    assert comparable(history) == comparable(straight_history)
    for name, array in straight.demo_buffer.state_dict().items():
        np.testing.assert_array_equal(resumed.demo_buffer.state_dict()[name], array, err_msg=name)
    assert_same_parameters(resumed.agent, straight.agent)


def test_demonstrations_change_training() -> None:
    histories = []
    for demos in (None, demos_of([0, 1])):
        trainer = make_trainer(resume_config(n_epochs=1))
        if demos is not None:
            trainer.load_demonstrations(demos)
        histories.append(trainer.run())
    assert histories[0][0]["critic_loss"] != histories[1][0]["critic_loss"]
    assert "bc_loss" in histories[1][0] and "bc_loss" not in histories[0][0]


def _train_with_demonstrations(rank: int, port: int, run_dir: str) -> dict[str, Any]:
    """A short overlapped data-parallel run; rank 0 has two demonstrations, rank 1 one."""
    from grasp_learner import distributed
    from tests.unit.test_distributed import WORLD_SIZE, numpy_state

    parallel = distributed.init(rank, WORLD_SIZE, "127.0.0.1", port)
    try:
        config = resume_config(n_epochs=2, overlap_updates=True, demo_batch_size=8)
        trainer = make_trainer(config, checkpoint_dir=Path(run_dir), parallel=parallel)
        trainer.load_demonstrations(demos_of([0, 1] if rank == 0 else [2]))
        count_after_demos = trainer.agent.obs_normalizer.count
        history = trainer.run()
        return {
            "history": history,
            "actor": numpy_state(trainer.agent.actor),
            "count_after_demos": count_after_demos,
        }
    finally:
        parallel.close()


def test_data_parallel_learners_each_sample_their_own_demonstrations(tmp_path: Path) -> None:
    from grasp_learner.run_dir import checkpoint_file
    from tests.unit.test_distributed import free_port, run_ranks

    first, second = run_ranks(_train_with_demonstrations, free_port(), str(tmp_path))
    assert first["count_after_demos"] == second["count_after_demos"] == 3 * HORIZON  # summed
    assert first["history"] == second["history"] and "bc_loss" in first["history"][-1]
    for name, value in first["actor"].items():
        np.testing.assert_array_equal(value, second["actor"][name])
    for rank, episodes in ((0, 2), (1, 1)):
        state = load_checkpoint(tmp_path / checkpoint_file(rank))
        assert state["demo_buffer"]["obs"].shape[0] == episodes


# --- parameters ----------------------------------------------------------------------------


def test_pick_and_place_demos_preset_is_pick_and_place_with_demonstrations() -> None:
    config = make_config("pick_and_place_demos", {})
    # Demonstrations instead of grasp starts: both supply episodes with the object in the air.
    assert config == dataclasses.replace(
        make_config("pick_and_place", {}),
        grasp_start_fraction=0.0,
        demo_batch_size=128,
        bc_weight=1000.0,
        q_filter=True,
    )
    for field, value in (("demo_batch_size", 0), ("bc_weight", -1.0)):
        with pytest.raises(ValueError, match=field):
            validate(dataclasses.replace(config, **{field: value}))
