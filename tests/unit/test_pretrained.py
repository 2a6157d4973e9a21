"""The policies that ship with grasp_learner: small, traceable, and still good on today's sim.

Each shipped policy is scored in-process (the gymnasium env, in the robot base frame as over
DDS) on episodes whose seeds no training used. A failure here means the simulator changed under
the policy: train it again with the command its manifest names, and export it anew.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from grasp_interface.spec import TaskSpec
from grasp_learner import pretrained
from grasp_learner.agent_file import load_agent, save_agent
from grasp_learner.config import make_config, make_saved_config
from grasp_learner.ddpg import DDPGAgent, is_policy_state, policy_state
from grasp_learner.run_agent import agent_for, policy_overrides
from grasp_learner.run_dir import AGENT_FILE, CONFIG_FILE, MANIFEST_FILE

SHIPPED = pretrained.names(pretrained.SOURCE_ROOT)
MAX_TOTAL_BYTES = 2_000_000
EPISODES = 20
SEED = 54321
"""Reset seeds SEED, SEED + 1, ...: no training run draws its episodes from them."""
MARGIN = 0.2
"""How far below its documented held-out success (100 episodes) a policy may score on these 20
before the test says the simulator changed under it."""


def _agent_for(run_dir: Path, env) -> DDPGAgent:
    assert is_policy_state(load_agent(run_dir / AGENT_FILE)), "a shipped agent holds the policy"
    return agent_for(run_dir, env.task_spec, env.backend.observation_layout())


def test_the_shipped_policies_are_small_and_name_what_trained_them():
    assert {"reach", "push", "pick_and_place", "tomato"} <= set(SHIPPED)
    total = sum(
        f.stat().st_size for name in SHIPPED for f in (pretrained.SOURCE_ROOT / name).iterdir()
    )
    assert total <= MAX_TOTAL_BYTES, f"{total} bytes of shipped policies"
    for name in SHIPPED:
        manifest = json.loads((pretrained.SOURCE_ROOT / name / MANIFEST_FILE).read_text())
        info = manifest["pretrained"]
        assert "./grasp train" in info["command"], name
        assert 0.0 <= info["held_out_success"] <= 1.0, name
        assert len(manifest["git_revision"]) == 40, name


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_policy_still_succeeds_on_its_task(name):
    from grasp_sim.gym_env import GraspGoalEnv

    run_dir = pretrained.SOURCE_ROOT / name
    manifest = json.loads((run_dir / MANIFEST_FILE).read_text())
    trained = manifest["environments"][0]["parameters"]
    env = GraspGoalEnv(
        task=trained["task"],
        reward_type=trained["reward_type"],
        control_mode=trained["control_mode"],
        soft_object=trained.get("soft_object") or None,
    )
    try:
        agent = _agent_for(run_dir, env)
        rng = np.random.default_rng(0)
        successes = []
        for episode in range(EPISODES):
            obs, _ = env.reset(seed=SEED + episode)
            while True:
                action = agent.act(obs["observation"][None], obs["desired_goal"][None], True, rng)[
                    0
                ]
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            successes.append(bool(info["is_success"]))
    finally:
        env.close()
    documented = manifest["pretrained"]["held_out_success"]
    assert np.mean(successes) >= documented - MARGIN, (
        f"{name}: {np.mean(successes):.2f} over {EPISODES} episodes, documented {documented}: "
        f"the sim changed under it; retrain it with: {manifest['pretrained']['command']}"
    )


def test_export_keeps_the_weights_the_test_episodes_act_with(tmp_path):
    config = make_config("reach", {"averaged_policy": True, "hidden_sizes": [8, 8]})
    agent = DDPGAgent(4, 3, 2, config)
    torch.manual_seed(1)
    for parameter in agent.actor_target.parameters():  # the average differs from the actor
        parameter.data.normal_()
    agent.obs_normalizer.update(np.random.default_rng(0).normal(size=(10, 4)))
    run = tmp_path / "run"
    run.mkdir()
    save_agent(run / AGENT_FILE, agent.state_dict())
    (run / CONFIG_FILE).write_text(
        json.dumps(
            {
                "preset": "reach",
                "hyperparameters": {"averaged_policy": True, "hidden_sizes": [8, 8]},
            }
        )
    )
    (run / MANIFEST_FILE).write_text(json.dumps({"seed": 0}))

    out = pretrained.export(run, tmp_path / "shipped" / "tiny", "./grasp train", "1.00", 1.0)
    state = load_agent(out / AGENT_FILE)
    assert is_policy_state(state) and set(state) == {"actor", "obs_normalizer", "goal_normalizer"}
    assert pretrained.resolve("tiny", tmp_path / "shipped") == out
    assert json.loads((out / MANIFEST_FILE).read_text())["pretrained"]["held_out_success"] == 1.0
    loaded = DDPGAgent(4, 3, 2, make_config("reach", {"hidden_sizes": [8, 8]}))
    loaded.load_policy_state_dict(state)
    obs, goals = np.random.default_rng(2).normal(size=(5, 4)), np.zeros((5, 3))
    rng = np.random.default_rng(0)
    expected = agent.act(obs, goals, True, rng)  # averaged_policy: the target actor
    np.testing.assert_array_equal(loaded.act(obs, goals, True, rng), expected)
    assert not np.allclose(expected, agent.act(obs, goals, True, rng, actor=agent.actor))
    assert policy_state(agent.state_dict(), False)["actor"].keys() == state["actor"].keys()
    # The other weights, chosen on validation episodes: the actor's, whatever the run's choice.
    out = pretrained.export(run, tmp_path / "latest", "./grasp train", "1.00", 1.0, "latest")
    latest = load_agent(out / AGENT_FILE)["actor"]
    assert all(torch.equal(latest[k], v) for k, v in agent.actor.state_dict().items())
    assert json.loads((out / MANIFEST_FILE).read_text())["pretrained"]["weights"] == "actor"


def test_an_unknown_name_lists_the_shipped_ones(tmp_path):
    with pytest.raises(ValueError, match="no pretrained policy 'nope'"):
        pretrained.resolve("nope", pretrained.SOURCE_ROOT)


def test_a_run_of_a_renamed_preset_keeps_its_saved_values():
    saved = {"hidden_sizes": [16], "gamma": 0.9}
    config = make_saved_config("a_preset_renamed_since", saved)
    assert tuple(config.hidden_sizes) == (16,) and config.gamma == 0.9
    with pytest.raises(ValueError, match="unknown preset"):
        make_config("a_preset_renamed_since", saved)


def test_a_policy_override_picks_the_weights_a_run_acts_with(tmp_path):
    # What evaluate's and scripts/soft_failures.py's `policy` choose, on a run whose own choice
    # is the latest weights.
    config = make_config("reach", {"hidden_sizes": [8, 8]})
    agent = DDPGAgent(4, 3, 2, config)
    torch.manual_seed(1)
    for parameter in agent.actor_target.parameters():
        parameter.data.normal_()
    run = tmp_path / "run"
    run.mkdir()
    save_agent(run / AGENT_FILE, agent.state_dict())
    (run / CONFIG_FILE).write_text(
        json.dumps({"preset": "reach", "hyperparameters": {"hidden_sizes": [8, 8]}})
    )
    spec = TaskSpec(
        task="reach", reward_type="sparse", observation_dim=4, goal_dim=3, action_dim=2,
        max_episode_steps=4,
    )  # fmt: skip
    obs, goals = np.random.default_rng(2).normal(size=(5, 4)), np.zeros((5, 3))

    def acts(policy):
        loaded = agent_for(run, spec, None, policy_overrides(policy))
        return loaded.act(obs, goals, True, np.random.default_rng(0))

    latest = agent.act(obs, goals, True, np.random.default_rng(0), actor=agent.actor)
    averaged = agent.act(obs, goals, True, np.random.default_rng(0), actor=agent.actor_target)
    np.testing.assert_array_equal(acts("run"), latest)
    np.testing.assert_array_equal(acts("latest"), latest)
    np.testing.assert_array_equal(acts("averaged"), averaged)
    with pytest.raises(ValueError, match="policy must be one of"):
        policy_overrides("best")
