"""LearnerConfig, the rl_games network it builds, the epoch statistics and the score."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tactile.learn.learner import CS_AVERAGING, BatchVecEnv, EpochStats, LearnerConfig, build_agent
from tactile.shared import core
from tactile.sim.batch import StepResult

from dummy_env import DummyBatchEnv

torch.set_num_threads(1)


def test_defaults_are_the_studys_settings_with_a_cpu_network():
    c = LearnerConfig()
    assert (c.gamma, c.tau, c.learning_rate, c.lr_schedule, c.kl_threshold) == (0.998, 0.95, 1e-4, "adaptive", 0.016)
    assert (c.seq_length, c.mini_epochs, c.e_clip, c.critic_coef, c.grad_norm, c.bounds_loss_coef) == (4, 4, 0.2, 4.0, 1.0, 1e-4)
    assert c.normalize_input and c.normalize_value and c.normalize_advantage and c.reward_scale == 0.01
    assert (c.dense_units, c.lstm_units, c.torch_threads) == (256, 256, 1)
    assert c.asymmetric_critic and c.critic_minibatches == 2, "IsaacGymEnvs' central value network"
    assert c.lr_update == "standard", "IsaacGymEnvs sets schedule_type: standard"
    s = LearnerConfig.study()
    assert (s.dense_units, s.lstm_units) == (1024, 512)


def test_overrides_apply_and_reject_unknown_keys_with_a_suggestion():
    c = LearnerConfig.from_overrides({"lstm_units": 64, "learning_rate": 1, "normalize_value": False})
    assert c.lstm_units == 64 and c.learning_rate == 1.0 and not c.normalize_value
    with pytest.raises(ValueError, match="did you mean `lstm_units`"):
        LearnerConfig.from_overrides({"lstm_unit": 64})
    with pytest.raises(ValueError, match="expects an integer"):
        LearnerConfig.from_overrides({"dense_units": 1.5})
    with pytest.raises(ValueError, match="true or false"):
        LearnerConfig.from_overrides({"normalize_input": 1})
    with pytest.raises(ValueError, match="lr_schedule"):
        LearnerConfig.from_overrides({"lr_schedule": "cosine"})


def test_network_is_dense_relu_then_lstm_then_heads():
    env = DummyBatchEnv(4, seed=0)
    agent = build_agent(LearnerConfig(dense_units=24, lstm_units=12, asymmetric_critic=False), BatchVecEnv(env), num_envs=4, horizon=8, seed=0)
    net = agent.model.a2c_network
    linears = [m for m in net.actor_mlp if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(env.obs_dim, 24)]
    assert any(isinstance(m, torch.nn.ReLU) for m in net.actor_mlp)
    lstm = [m for m in net.modules() if isinstance(m, torch.nn.LSTM)]
    assert len(lstm) == 1 and (lstm[0].input_size, lstm[0].hidden_size) == (24, 12)
    assert (net.mu.in_features, net.mu.out_features) == (12, env.action_dim)
    assert net.value.in_features == 12
    assert agent.normalize_input and agent.normalize_value and agent.is_rnn
    assert torch.get_num_threads() == 1


def test_the_critic_is_a_separate_network_on_the_privileged_state():
    env = DummyBatchEnv(4, seed=0)
    agent = build_agent(LearnerConfig(dense_units=24, lstm_units=12), BatchVecEnv(env, privileged=True), num_envs=4, horizon=8, seed=0)
    assert agent.has_central_value
    critic = agent.central_value_net.model.a2c_network
    first = [m for m in critic.actor_mlp if isinstance(m, torch.nn.Linear)][0]
    assert first.in_features == env.state_dim != env.obs_dim
    assert agent.central_value_net.minibatch_size == 4 * 8 // 2
    assert agent.schedule_type == "standard"


def _step(n, done, successes, dropped=None, reward=1.0):
    z = np.zeros(n, bool)
    return StepResult(
        obs=np.zeros((n, 2), np.float32), reward=np.full(n, reward, np.float32), terminated=np.asarray(done, bool), truncated=z,
        reward_terms={"a": np.full(n, reward, np.float32)}, successes=np.asarray(successes), goal_reached=z,
        dropped=np.asarray(dropped if dropped is not None else done, bool), rot_error=np.zeros(n, np.float32), pos_error=np.zeros(n, np.float32),
    )


def test_consecutive_successes_is_the_isaacgym_running_average():
    s = EpochStats(2)
    s.update(_step(2, [False, False], [1, 0]))
    assert s.consecutive_successes == 0.0  # no finished episode yet
    s.update(_step(2, [True, False], [3, 0]))
    assert s.consecutive_successes == pytest.approx(CS_AVERAGING * 3)
    s.update(_step(2, [True, True], [2, 4]))
    assert s.consecutive_successes == pytest.approx(CS_AVERAGING * 3 + (1 - CS_AVERAGING) * CS_AVERAGING * 3)
    m = s.summary()
    assert m["episodes_finished"] == 3 and m["consecutive_successes_mean"] == pytest.approx(3.0)
    assert m["episode_return"] == pytest.approx((2 + 1 + 3) / 3) and m["drop_rate"] == 1.0 and m["success_rate"] == 1.0
    assert m["reward_a"] == pytest.approx(1.0)


def test_the_result_summary_is_the_cores():
    sc = core.curve_summary([0.0, 2.0, 4.0])
    assert sc["smoothing_window"] == core.SMOOTHING_WINDOW == 50
    assert sc["score_kind"] == "tail" and sc["score"] == 4.0  # the last quarter of 3 epochs: the last one
    assert sc["smoothed_final"] == 2.0 and sc["final_consecutive_successes"] == 4.0
    assert sc["auc_per_epoch"] == pytest.approx((0 + 1 + 2) / 3)  # the study's mean of the smoothed curve
