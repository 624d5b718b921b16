"""The RL task of issue 29: rs_gym/intersection-dense-v1, DQN and the ego-attention extractor."""

from __future__ import annotations

import hashlib
import importlib.util
import math
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rs_gym  # noqa: F401  (registers the environments)
from envs.dense import EGO_FEATURES, EGO_ROUTES, DenseIntersectionEnv, DenseIntersectionEnvV1
from envs.ego import ego_speed_model
from envs.spaces import FEATURES, TargetSpeedAction, TargetSpeedEgo
from policies.sb3 import load_hyperparams, load_policy, observation_config
from policies.sb3.attention import EgoAttentionExtractor
from policies.sb3.config import TrainArgs, hyperparams_keys
from policies.sb3.training import latest_model, pack_replay_buffer, resume, saved_timesteps, train
from rs_gym.registration import ENV_IDS, SHORT_NAMES
from rs_gym.wrappers import RiskShadowingObservation

V0 = "rs_gym/intersection-dense-v0"
V1 = "rs_gym/intersection-dense-v1"
ROOT = Path(__file__).resolve().parents[1]
COLUMNS = len(FEATURES) + len(EGO_FEATURES)
pytestmark = pytest.mark.filterwarnings("ignore:tensorboard is not installed")


def make(env_id: str = V1, **config: Any) -> gym.Env:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)
        return gym.make(env_id, config=config)


def rollout(env: gym.Env, seed: int, actions: list[int]) -> tuple[list[np.ndarray], list[float]]:
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        rewards.append(float(reward))
        if terminated or truncated:
            break
    return observations, rewards


# -- the env id and its defaults -----------------------------------------------------------


def test_v1_is_registered_with_the_rl_defaults() -> None:
    assert V1 in gym.registry and V1 in ENV_IDS and SHORT_NAMES["dense-v1"] == V1
    env = make()
    base = env.unwrapped
    assert type(base) is DenseIntersectionEnvV1
    assert env.action_space == gym.spaces.Discrete(5)
    assert env.observation_space.shape == (16, COLUMNS)
    assert isinstance(base.action_type, TargetSpeedAction)
    assert base.action_type.target_speeds == (0.0, 3.0, 6.0, 9.0, 12.0)
    assert base.action_type.speed_bounds() == (3.0, 6.0, 12.0)
    config = base.config
    assert (config["policy_frequency"], config["simulation_frequency"]) == (1, 20)
    assert config["comfort_reward"] == 0.0 and config["time_reward"] < 0.0
    assert config["observation_frame"] == "rotated" and config["observation_ego_features"]
    model = ego_speed_model(env)  # what the shadowing wrapper assumes the ego can do
    assert (model.speed_up, model.brake, model.top_speed) == (3.0, 6.0, 12.0)


def test_v1_passes_gymnasiums_and_sb3s_check_env() -> None:
    env = make(randomize=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env = make(observation_flatten=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped, warn=True)


def test_two_envs_with_the_same_seed_run_the_same_episode() -> None:
    actions = [int(a) for a in np.random.default_rng(0).integers(5, size=40)]
    first = make(randomize=True, ego_route="left")
    second = make(randomize=True, ego_route="left")
    for seed in (3, 8):
        second.reset(seed=seed + 100)  # another pool history: states are built when drawn
        obs_a, rewards_a = rollout(first, seed, actions)
        obs_b, rewards_b = rollout(second, seed, actions)
        assert rewards_a == rewards_b
        for a, b in zip(obs_a, obs_b, strict=True):
            np.testing.assert_array_equal(a, b)
    other, _ = rollout(first, 4, actions)
    assert not np.array_equal(other[0], obs_a[0])


# -- reward, observation, action -----------------------------------------------------------


def test_the_time_cost_makes_standing_worse_than_driving_on_an_empty_road() -> None:
    returns = {}
    for name, action in (("stand", 0), ("drive", 3)):  # target 0 m/s, 9 m/s
        env = make(flow_rate=0.0)
        env.reset(seed=0)
        total, done, info = 0.0, False, {}
        while not done:
            _, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns[name] = (total, info)
    stand, stand_info = returns["stand"]
    drive, drive_info = returns["drive"]
    assert drive_info["goal_reached"] and not stand_info["goal_reached"]
    assert stand_info["rewards"]["time_reward"] == 1.0  # one second per step
    # standing: 40 s at -0.05/s, plus the progress of braking from 8 m/s (about 6 m of ~90 m)
    assert stand == pytest.approx(-2.0, abs=0.1)
    assert drive > 1.0 > 0.0 > stand
    assert stand_info["rewards"]["timeout_reward"] == 1.0  # reported, weight 0 in v1


def test_the_ego_row_holds_the_route_and_the_distances_to_stop_line_and_goal() -> None:
    for k, route in enumerate(EGO_ROUTES):
        env = make(ego_route=route, observation_frame="absolute")
        obs, info = env.reset(seed=k)
        base = env.unwrapped
        ego_row = obs[0]
        one_hot = np.zeros(3)
        one_hot[k] = 1.0
        np.testing.assert_array_equal(ego_row[7:10], one_hot)
        assert ego_row[10] == pytest.approx(45.0 / 120.0, abs=1e-6)  # start 55 m, stop line 100
        goal = base.scenario.goal
        assert ego_row[11] == pytest.approx((goal - 55.0) / 120.0, abs=1e-6)
        others = obs[1:]
        np.testing.assert_array_equal(others[:, len(FEATURES) :], 0.0)  # the ego's row only
        present = np.array([i is not None for i in info["agent_ids"][1:]])
        np.testing.assert_array_equal(others[:, 0], present.astype(np.float32))
        np.testing.assert_array_equal(others[~present], 0.0)  # all-zero rows: absent
        s0 = base.ego.s
        obs, *_ = env.step(4)
        travelled = base.ego.s - s0
        assert travelled > 5.0
        assert obs[0, 10] == pytest.approx((45.0 - travelled) / 120.0, abs=1e-6)
        assert obs[0, 11] == pytest.approx((goal - 55.0 - travelled) / 120.0, abs=1e-6)


@pytest.mark.parametrize("frame", ["relative", "rotated"])
def test_relative_frames_give_the_others_as_the_ego_sees_them(frame: str) -> None:
    env = make(observation_frame=frame, ego_route="left")
    obs, info = env.reset(seed=2)
    base = env.unwrapped
    ego = base.ego
    vehicles = {v.agent_id: v for v in base.flow_road.background}
    ids = [i for i in info["agent_ids"][1:] if i is not None]
    assert ids
    absolute = make(V0, ego_route="left")  # the ego's row is the absolute one in every frame
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    for row, agent in zip(obs[1:], ids, strict=False):
        v = vehicles[agent]
        d = np.asarray(v.position) - np.asarray(ego.position)
        dv = v.speed * np.array([math.cos(v.heading), math.sin(v.heading)]) - ego.speed * np.array(
            [c, s]
        )
        if frame == "rotated":
            d = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
            dv = np.array([c * dv[0] + s * dv[1], -s * dv[0] + c * dv[1]])
            heading = (math.cos(v.heading - ego.heading), math.sin(v.heading - ego.heading))
        else:
            heading = (math.cos(v.heading), math.sin(v.heading))
        expected = [1.0, *np.clip(d / 120.0, -1, 1), *np.clip(dv / 20.0, -1, 1), *heading]
        np.testing.assert_allclose(row[:7], expected, atol=1e-6)
    assert absolute.observation_space.shape == (16, len(FEATURES))
    assert obs[0, 1] == pytest.approx((ego.position[0]) / 120.0, abs=1e-6)


def test_the_discrete_action_never_exceeds_its_speed_bounds(monkeypatch: Any) -> None:
    frames: list[tuple[float, float]] = []
    step = TargetSpeedEgo.step

    def recording_step(self: TargetSpeedEgo, dt: float) -> None:
        step(self, dt)
        frames.append((self.speed, self.applied_acceleration))

    monkeypatch.setattr(TargetSpeedEgo, "step", recording_step)
    rng = np.random.default_rng(1)
    env = make(flow_rate=0.0, randomize=True, ego_route="right")  # no collisions: pure control
    up, brake, top = env.unwrapped.action_type.speed_bounds()
    for seed in range(6):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(5)))
            done = terminated or truncated
    for frequency in (20, 2):  # a decision every frame; and every 10 frames
        env = make(flow_rate=0.0, policy_frequency=frequency, target_speeds=(0.0, 9.0, 14.0))
        up, brake, top = env.unwrapped.action_type.speed_bounds()
        assert (up, brake, top) == (3.0, 6.0, 14.0)
        env.reset(seed=0)
        for _ in range(200):
            _, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
            if terminated or truncated:
                env.reset()
    speeds, accelerations = np.array(frames).T
    assert len(speeds) > 2000
    assert speeds.max() <= 14.0 + 1e-9 and speeds.min() >= 0.0
    assert accelerations.max() <= 3.0 + 1e-9 and accelerations.min() >= -6.0 - 1e-9
    assert accelerations.max() > 2.9 and accelerations.min() < -5.9  # the bounds are reached


def test_discrete_actions_are_checked() -> None:
    env = make(flow_rate=0.0)
    env.reset(seed=0)
    for action in (np.int64(2), np.array([4]), np.array(1), 0):
        env.step(action)
    for bad in (5, -1, 2.0, np.array([1.5]), True, None, "1", np.array([1, 2])):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    base = env.unwrapped
    assert int(base.acceleration_to_action(0.0)) == int(
        np.argmin(np.abs(np.array(base.action_type.target_speeds) - base.ego.speed))
    )
    assert base.action_to_acceleration(4) <= 3.0


BAD_VALUES: dict[str, list[Any]] = {
    "action_type": ["box", None, 1],
    "target_speeds": [(), (0.0, 6.0), (3.0, 1.0, 12.0), (-1.0, 12.0), (0.0, 50.0), "fast"],
    "observation_frame": ["ego", None],
    "observation_ego_features": [1, "yes"],
    "time_reward": [math.nan, "-1", None],
    "timeout_reward": [math.inf],
    "warmup_pool": [-1, 2.5, True, 20_000],
    "warmup_pool_jitter": [-1.0, math.nan, 100.0],  # 100 > 2 * warmup (40 s)
    "warmup_pool_seed": [-3, 1.0],
    "policy_frequency": [0],
}


@pytest.mark.parametrize(
    ("key", "value"),
    [(key, value) for key, values in BAD_VALUES.items() for value in values],
    ids=[f"{key}={value!r}" for key, values in BAD_VALUES.items() for value in values],
)
def test_bad_rl_keys_raise_naming_the_key(key: str, value: Any) -> None:
    with pytest.raises(ValueError, match=key):
        DenseIntersectionEnvV1(config={key: value})


def test_the_continuous_action_keeps_its_5_hz_floor() -> None:
    with pytest.raises(ValueError, match="policy_frequency must be >= 5 Hz with the continuous"):
        DenseIntersectionEnvV1(config={"action_type": "continuous"})
    env = DenseIntersectionEnvV1(config={"action_type": "continuous", "policy_frequency": 5})
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)


def test_the_shadowing_wrapper_works_unchanged_on_v1() -> None:
    env = RiskShadowingObservation(make(ego_route="left"))
    obs, info = env.reset(seed=1)
    assert env.observation_space.shape == (16, COLUMNS)
    for _ in range(6):
        obs, _, terminated, truncated, info = env.step(2)
        ids = info["agent_ids"]
        for row, agent in zip(obs, ids, strict=True):
            if agent is None or agent in info["filtered"]:
                np.testing.assert_array_equal(row, 0.0)
            else:
                assert row[0] == 1.0
        assert obs[0, 7:10].tolist() == [0.0, 1.0, 0.0]  # the ego is never blanked
        if terminated or truncated:
            break


# -- the warm-up pool ------------------------------------------------------------------------


def test_the_pool_starts_traffic_like_v0s_warm_up() -> None:
    """Vehicles present at the ego's entry over 24 seeds (the full comparison: 100 seeds)."""
    counts = {}
    for name, cls in (("v0", DenseIntersectionEnv), ("v1", DenseIntersectionEnvV1)):
        env = cls(config={"ego_route": "left", "flow_rate": "light"})
        counts[name] = []
        for seed in range(24):
            _, info = env.reset(seed=seed)
            counts[name].append(info["agents_present"])
    assert abs(np.mean(counts["v0"]) - np.mean(counts["v1"])) < 1.5
    assert min(counts["v1"]) >= 1
    env = DenseIntersectionEnvV1(config={"warmup_pool_seed": 1, "flow_rate": "light"})
    _, info = env.reset(seed=0)
    assert info["background_collisions"] == 0


# -- v0 is unchanged -------------------------------------------------------------------------

# Recorded from the code before v1 was added (commit c2e4bfb): sha256 of every observation of
# the episode, the return, the step count.
V0_REFERENCE = {
    ("straight", 0): (
        "e8a222c81578d79ba4a61bfa640c16f51fb31b72f5dbcb3b68b2758abf47735c",
        -0.3002755692087976,
    ),
    ("left", 3): (
        "c8a3949dbb29807d4997288d063db6dadc19ffd52334372a29df2133a961eae2",
        -0.27957723243411725,
    ),
}


@pytest.mark.parametrize(("route", "seed"), list(V0_REFERENCE))
def test_v0_is_unchanged(route: str, seed: int) -> None:
    env = make(V0, ego_route=route, randomize=True)
    obs, _ = env.reset(seed=seed)
    digest = hashlib.sha256(obs.tobytes())
    rewards = []
    actions = [0.5, 0.5, 0.0, -0.3, 1.0, -1.0, 0.2]
    for k in range(40):
        obs, reward, terminated, truncated, _ = env.step(
            np.array([actions[k % len(actions)]], dtype=np.float32)
        )
        digest.update(obs.tobytes())
        rewards.append(reward)
        if terminated or truncated:
            break
    sha, total = V0_REFERENCE[(route, seed)]
    assert len(rewards) == 40
    assert float(np.sum(rewards)) == total
    assert digest.hexdigest() == sha
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert env.observation_space.shape == (16, len(FEATURES))


# -- the ego-attention extractor -------------------------------------------------------------


def test_the_extractor_ignores_what_a_masked_row_holds() -> None:
    space = gym.spaces.Box(-1.0, 1.0, (16, COLUMNS), np.float32)
    torch.manual_seed(0)
    extractor = EgoAttentionExtractor(space, embed_dim=16, heads=4)
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (8, 16, COLUMNS)).astype(np.float32)
    obs[:, :, 0] = 1.0
    obs[:, 5:9, 0] = 0.0  # masked rows, with content
    obs[:, 12:, :] = 0.0  # empty rows
    changed = obs.copy()
    changed[:, 5:9, 1:] = rng.uniform(-1, 1, (8, 4, COLUMNS - 1))
    changed[:, 12:, 1:] = 0.7  # an empty row's content, presence still 0
    with torch.no_grad():
        a = extractor(torch.as_tensor(obs))
        b = extractor(torch.as_tensor(changed))
        weights = extractor.attention_weights(torch.as_tensor(obs))
        present = obs.copy()
        present[:, 6, 0] = 1.0  # the same row, present: it counts
        c = extractor(torch.as_tensor(present))
    assert a.shape == (8, 32)
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)
    assert torch.all(weights[:, :, 5:9] == 0) and torch.all(weights[:, :, 12:] == 0)
    torch.testing.assert_close(weights.sum(-1), torch.ones(8, 4))
    # a blanked ego row is still attended to (no NaN from an all-masked softmax)
    obs[:, 0, 0] = 0.0
    with torch.no_grad():
        assert torch.isfinite(extractor(torch.as_tensor(obs))).all()


def test_the_extractor_rejects_what_it_cannot_read() -> None:
    with pytest.raises(ValueError, match="observation_flatten=False"):
        EgoAttentionExtractor(gym.spaces.Box(-1, 1, (16 * COLUMNS,), np.float32))
    space = gym.spaces.Box(-1, 1, (4, 7), np.float32)
    with pytest.raises(ValueError, match="embed_dim"):
        EgoAttentionExtractor(space, embed_dim=10, heads=4)
    with pytest.raises(ValueError, match="presence_index"):
        EgoAttentionExtractor(space, presence_index=7)


# -- DQN through train.py --------------------------------------------------------------------


def test_dqn_hyperparameters() -> None:
    params = load_hyperparams("dqn", V1)
    assert params["policy"] == "MlpPolicy" and params["gamma"] == 0.95
    quantiles = load_hyperparams("qrdqn", V1)  # the same recipe, one change: the learner
    assert quantiles.pop("policy_kwargs") == {"net_arch": [256, 256], "n_quantiles": 50}
    assert quantiles.pop("max_grad_norm") == 10  # DQN's default clip (QRDQN has none)
    assert {k: v for k, v in params.items() if k not in ("policy_kwargs",)} == quantiles
    assert "action_noise_std" not in hyperparams_keys("dqn")
    assert "exploration_fraction" in hyperparams_keys("dqn")
    with pytest.raises(ValueError, match="exploration_final_eps"):
        load_hyperparams("dqn", V1, overrides={"exploration_final_eps": 2.0})
    with pytest.raises(ValueError, match="unknown extractor"):
        TrainArgs(extractor="cnn")
    with pytest.raises(ValueError, match="ego_route with --scenario"):
        TrainArgs(env_options={"ego_route": "left"})


@pytest.mark.parametrize("algo", ["dqn", "qrdqn", "qrdqn-cvar"])
def test_dqn_with_attention_trains_256_steps_and_reloads(
    algo: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    spec = importlib.util.spec_from_file_location("train_script", ROOT / "train.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    argv = [
        *("--algo", algo, "--env", "dense-v1", "--extractor", "attention"),
        *("--scenario", "left", "--randomize", "--timesteps", "256", "--seed", "3"),
        *("--runs-dir", str(tmp_path), "--eval-freq", "256", "--eval-episodes", "1"),
        *("--checkpoint-freq", "0", "--no-progress-bar", "--env-options", "flow_rate=light"),
        *("--hp", "policy_kwargs={net_arch: [16], features_extractor_kwargs: {embed_dim: 8}"),
    ]
    argv[-1] += ", cvar_alpha: 0.5}" if algo == "qrdqn-cvar" else "}"
    assert module.main(argv) == 0
    run_dir = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert (run_dir / "model.zip").is_file() and (run_dir / "replay_buffer.pkl").is_file()
    config = observation_config(str(run_dir))
    assert config == {"observation_flatten": False, "flow_rate": "light"}  # what evaluation uses
    env = make(**config, ego_route="left")
    model = load_policy(str(run_dir), env)
    assert type(model).__name__ == {"dqn": "DQN", "qrdqn": "QRDQN", "qrdqn-cvar": "CVaRQRDQN"}[algo]
    q_net = model.policy.q_net if algo == "dqn" else model.policy.quantile_net
    if algo == "qrdqn-cvar":  # the risk level travels with the saved model
        assert model.cvar_alpha == q_net.cvar_alpha == 0.5
    assert isinstance(q_net.features_extractor, EgoAttentionExtractor)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))


def test_the_others_turns_are_observed_when_asked() -> None:
    import gymnasium as gym

    env = gym.make("rs_gym/intersection-dense-v1", config={"observation_turns": True})
    obs, info = env.reset(seed=3)
    vehicles = env.unwrapped.observed_vehicles()
    names = {2: "straight", 1: "left", 3: "right"}
    checked = 0
    for row, vehicle in enumerate(vehicles[1 : len(info["agent_ids"])], start=1):
        entry, exit_ = vehicle.track.route[1][0], vehicle.track.route[1][1]
        turn = names[(int(exit_[2:]) - int(entry[2:])) % 4]
        one_hot = obs[row, 7:10]
        assert one_hot.tolist() == [float(turn == n) for n in ("straight", "left", "right")]
        assert not obs[row, 10:].any()  # the distances stay the ego's
        checked += 1
    assert checked >= 3
    plain, _ = gym.make("rs_gym/intersection-dense-v1").reset(seed=3)
    assert not plain[1:, 7:].any()  # off by default


def test_checkpoints_keep_the_newest_buffer_and_a_packed_one_resumes(tmp_path: Path) -> None:
    # A stopped DQN run carried in git: the newest checkpoint and its gzipped buffer only.
    args = TrainArgs(
        algo="dqn", env="dense-v1", extractor="attention", scenarios=["left"], randomize=True,
        timesteps=96, seed=3, runs_dir=str(tmp_path), eval_freq=0, checkpoint_freq=32,
        progress_bar=False, env_options={"flow_rate": "light"},
        hp={"learning_starts": 16, "policy_kwargs": {"net_arch": [8],
            "features_extractor_kwargs": {"embed_dim": 8}}},
    )  # fmt: skip
    run_dir = train(args)
    folder = run_dir / "checkpoints"
    assert sorted(p.name for p in folder.glob("model_replay_buffer_*")) == [
        "model_replay_buffer_96_steps.pkl"
    ]
    assert len(list(folder.glob("model_*_steps.zip"))) == 3  # every checkpoint's model stays
    (run_dir / "model.zip").unlink()  # as if stopped at its last checkpoint
    (run_dir / "replay_buffer.pkl").unlink()
    carried = pack_replay_buffer(run_dir)
    assert [p.name for p in carried] == [
        "model_96_steps.zip",
        "model_replay_buffer_96_steps.pkl.gz",
    ]
    raw = folder / "model_replay_buffer_96_steps.pkl"
    size = raw.stat().st_size
    raw.unlink()  # a fresh checkout: only the packed buffer travelled
    model, replay = latest_model(run_dir)
    assert model.name == "model_96_steps.zip" and replay == raw and raw.stat().st_size == size
    resume(run_dir, timesteps=128, trust_run=True)
    assert saved_timesteps(run_dir / "model.zip") == 128


def test_the_cvar_ranks_a_rare_crash_below_a_sure_wait() -> None:
    import torch

    from policies.sb3.risk_averse import cvar

    # go: +2 in 90 % of the outcomes, -5 in 10 %; wait: +1 always (mean go 1.3 > 1)
    go = torch.tensor([-5.0] * 5 + [2.0] * 45)
    wait = torch.ones(50)
    quantiles = torch.stack([go, wait], dim=1)[None]  # (1, 50, 2)
    assert cvar(quantiles, 1.0).argmax().item() == 0  # QR-DQN's mean goes
    assert cvar(quantiles, 0.25).argmax().item() == 1  # the worst quarter waits
    assert torch.allclose(cvar(quantiles, 0.25)[0, 0], torch.tensor((5 * -5.0 + 8 * 2.0) / 13))
    with pytest.raises(
        ValueError, match=r"'policy_kwargs.cvar_alpha' must be a number > 0 and <= 1"
    ):
        load_hyperparams("qrdqn-cvar", V1, overrides={"policy_kwargs": {"cvar_alpha": 0.0}})
