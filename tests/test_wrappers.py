"""The risk shadowing observation wrapper."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import rs_gym
from rs_gym.multipath import risk_shadowing_hypotheses
from rs_gym.wrappers import BlankMode, RiskShadowingObservation, sound_config

EGOS = ["auto", "constant_speed"]  # the sound default and the paper's ego

ENV_SCENARIOS = [
    ("rs_gym/intersection-v0", "truck_obstruction"),
    ("rs_gym/intersection-v0", "crossing"),
    ("rs_gym/following-v0", "strong_brake"),
]


def make(
    env_id: str = "rs_gym/intersection-v0",
    scenario: str = "truck_obstruction",
    flatten: bool = False,
    blank: BlankMode = "filtered",
    ego: str = "auto",
) -> RiskShadowingObservation:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make(env_id, config={"scenario": scenario, "observation_flatten": flatten})
    return RiskShadowingObservation(env, blank=blank, ego_behaviour=ego)  # type: ignore[arg-type]


def expected_filtered(env: RiskShadowingObservation) -> tuple[str, ...]:
    """What the wrapper's filter gives on the current state, computed independently."""
    ego, others = env.unwrapped.agents()
    if env.ego_behaviour is None:
        return rs_gym.risk_shadowing(ego, others).filtered
    model = env.unwrapped.ego_speed_model(8.0)
    return risk_shadowing_hypotheses(
        ego, others, sound_config(), ego_behaviour=model, ego_stops=False
    ).filtered


@pytest.mark.parametrize("ego", EGOS)
def test_filtered_rows_are_blank_and_named(ego: str) -> None:
    env = make(ego=ego)
    obs, info = env.reset(seed=0)
    result = env.last_result
    assert result is not None and "car" in result.filtered
    assert info["filtered"] == [k for k in info["agent_ids"] if k in result.filtered]
    for row, key in enumerate(info["agent_ids"]):
        if key in result.filtered:
            assert not obs[row].any()
        else:
            assert obs[row, 0] == 1.0  # present
    assert obs in env.observation_space


@pytest.mark.parametrize("ego", EGOS)
def test_matches_the_filter_at_every_step(ego: str) -> None:
    env = make(ego=ego)
    plain_obs, _ = env.unwrapped.reset(seed=3)
    obs, info = env.reset(seed=3)
    for _ in range(40):
        expected = expected_filtered(env)
        assert set(info["filtered"]) == set(expected)
        raw = env.unwrapped.observation_type.observe()
        for row, key in enumerate(info["agent_ids"]):
            if key in expected:
                assert not obs[row].any()
            else:
                np.testing.assert_array_equal(obs[row], raw[row])
        obs, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        if terminated or truncated:
            break
    assert plain_obs.shape == obs.shape


@pytest.mark.parametrize(("env_id", "scenario"), ENV_SCENARIOS, ids=lambda v: str(v))
def test_checkers_pass_without_warnings(env_id: str, scenario: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # gymnasium always notes that a wrapped env differs from its unwrapped version:
        # that note is the point of this test, every other warning fails it.
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")
        check_env(make(env_id, scenario), skip_render_check=True)
        # SB3 recommends flat vectors for its MLP policies.
        sb3_check_env(make(env_id, scenario, flatten=True), warn=True)


def test_flattened_observations_are_blanked_row_by_row() -> None:
    rows_env, flat_env = make(), make(flatten=True)
    rows_obs, info = rows_env.reset(seed=1)
    flat_obs, _ = flat_env.reset(seed=1)
    assert info["filtered"]
    np.testing.assert_array_equal(flat_obs, rows_obs.reshape(-1))


def test_rejects_an_env_without_agents() -> None:
    with pytest.raises(ValueError, match="has no agents"):
        RiskShadowingObservation(gym.make("CartPole-v1"))


def test_behaviour_with_expiring_shadows_runs_the_hypotheses_filter() -> None:
    # rs_gym.risk_shadowing refuses the pair; the wrapper then filters with the hypotheses
    # filter (the ego at constant speed, its area cut as the paper's), for both egos
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make("rs_gym/intersection-v0", config={"scenario": "truck_obstruction"})
    config = rs_gym.ShadowingConfig(
        behaviour=rs_gym.behaviour.BehaviourModel(brake=4.0), expiring_shadows=True
    )
    with pytest.raises(ValueError, match=r"cannot be combined with rs_gym\.risk_shadowing"):
        rs_gym.risk_shadowing(*env.unwrapped.agents(), config)
    paper = RiskShadowingObservation(env, config, ego_behaviour="constant_speed")
    _, info = paper.reset(seed=0)
    expected = risk_shadowing_hypotheses(*env.unwrapped.agents(), config)
    assert info["filtered"] == [k for k in info["agent_ids"] if k in expected.filtered]
    assert RiskShadowingObservation(env, config).config.expiring_shadows


def test_the_ego_model_is_checked_and_read_from_the_env() -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make("rs_gym/intersection-v0", config={"scenario": "truck_obstruction"})
    with pytest.raises(ValueError, match="ego_behaviour must be"):
        RiskShadowingObservation(env, ego_behaviour="constant")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="config must be a ShadowingConfig"):
        RiskShadowingObservation(env, {"horizon": 8.0})  # type: ignore[arg-type]
    wrapped = RiskShadowingObservation(env)
    model = wrapped.ego_behaviour
    assert model is not None and (model.speed_up, model.brake) == (3.0, 6.0)  # (-6, 3) m/s^2
    assert model.pull_away == 3.0 and model.speed_gain == 3.0 * wrapped.config.horizon
    assert RiskShadowingObservation(env, ego_behaviour="constant_speed").ego_behaviour is None
    assert wrapped.spec is not None
    assert wrapped.spec.additional_wrappers[-1].kwargs["ego_behaviour"] == "auto"


def _factory() -> gym.Env:
    import rs_gym  # noqa: F401  (registers the envs in the worker)

    return make()


@pytest.mark.parametrize("vec_cls", [DummyVecEnv, SubprocVecEnv])
def test_works_in_vectorised_envs(vec_cls: type) -> None:
    vec = vec_cls([_factory, _factory])
    try:
        vec.seed(0)
        obs = vec.reset()
        assert obs.shape[0] == 2
        for _ in range(5):
            obs, _, _, infos = vec.step(np.zeros((2, 1), dtype=np.float32))
        assert all("filtered" in info for info in infos)
    finally:
        vec.close()


@pytest.mark.parametrize("ego", EGOS)
def test_reach_only_keeps_the_shadowed_car_of_truck_obstruction(ego: str) -> None:
    # At the start of truck_obstruction the turning truck shadows the fast car: the default
    # wrapper blanks the car, the reach-only one keeps its row; info is the same in both.
    obs, info = make(blank="out_of_reach", ego=ego).reset(seed=0)
    full_obs, full_info = make(ego=ego).reset(seed=0)
    row = info["agent_ids"].index("car")
    assert info["filtered"] == full_info["filtered"] and "car" in info["filtered"]
    assert not full_obs[row].any()
    assert obs[row, 0] == 1.0 and obs[row].any()
    np.testing.assert_array_equal(np.delete(obs, row, axis=0), np.delete(full_obs, row, axis=0))


@pytest.mark.parametrize("ego", EGOS)
@pytest.mark.parametrize("scenario", ["crossing", "truck_obstruction"])
def test_reach_only_blanks_exactly_the_out_of_reach_rows(scenario: str, ego: str) -> None:
    env = make(scenario=scenario, blank="out_of_reach", ego=ego)
    obs, info = env.reset(seed=0)
    seen: set[str] = set()
    for _ in range(60):
        result = env.last_result
        assert result is not None
        raw = env.unwrapped.observation_type.observe()
        assert info["filtered"] == [k for k in info["agent_ids"] if k in result.filtered]
        out = tuple(k for k in info["agent_ids"] if result.reason.get(k) == "out_of_reach")
        assert env.last_blanked == out
        for row, key in enumerate(info["agent_ids"]):
            reason = result.reason.get(key, "ego")
            seen.add(reason)
            if reason == "out_of_reach":
                assert not obs[row].any()
            else:  # the ego, relevant and shadowed agents: as observed
                np.testing.assert_array_equal(obs[row], raw[row])
        obs, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        if terminated or truncated:
            break
    # the scene has both kinds of filtered agents along the way (steps 0 and ~45)
    assert {"shadowed", "out_of_reach"} <= seen


def test_blank_mode_is_checked_and_recorded() -> None:
    with pytest.raises(ValueError, match="unknown blank mode 'shadowed'"):
        make(blank="shadowed")  # type: ignore[arg-type]
    env = make(blank="out_of_reach")
    assert env.blank == "out_of_reach" and env.last_blanked == ()
    _, info = env.reset(seed=0)
    assert set(env.last_blanked) <= set(info["filtered"])
    assert env.spec is not None  # RecordConstructorArgs: the mode is in the env's spec
    assert env.spec.additional_wrappers[-1].kwargs["blank"] == "out_of_reach"


def test_the_random_mask_blanks_as_many_rows_as_the_filter() -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        make_dense = lambda: gym.make("rs_gym/intersection-dense-v0", config={"ego_route": "left"})  # noqa: E731
    filtered = RiskShadowingObservation(make_dense())
    random_mask = RiskShadowingObservation(make_dense(), blank="random")
    again = RiskShadowingObservation(make_dense(), blank="random")
    _, info_f = filtered.reset(seed=4)
    obs_r, info_r = random_mask.reset(seed=4)
    again.reset(seed=4)
    differs = False
    for _ in range(30):
        assert info_r["filtered"] == info_f["filtered"]  # the filter's verdict, the same traffic
        assert len(random_mask.last_blanked) == len(filtered.last_blanked)
        assert random_mask.last_blanked == again.last_blanked  # seeded by reset
        assert "ego" not in random_mask.last_blanked
        differs |= random_mask.last_blanked != filtered.last_blanked
        for row, key in enumerate(info_r["agent_ids"]):
            blank = key is None or key in random_mask.last_blanked  # None: an empty row
            assert blank == (not obs_r[row].any())
        action = np.zeros(1, dtype=np.float32)
        _, *_, info_f = filtered.step(action)
        obs_r, *_, info_r = random_mask.step(action)
        again.step(action)
    assert differs


def test_row_ids_must_name_every_row() -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make("rs_gym/intersection-v0", config={"scenario": "truck_obstruction"})
    short = RiskShadowingObservation(
        env,
        agents=env.unwrapped.agents,
        row_ids=lambda: ["ego", "car"],  # three rows observed
        ego_behaviour="constant_speed",
    )
    with pytest.raises(ValueError, match=r"2 row ids .* observation of 3 rows"):
        short.reset(seed=0)


def test_row_ids_of_a_flattened_observation_must_name_every_row() -> None:
    # 3 rows of 7 features flattened to 21 values: 7 ids divide it (width 3) but misname it
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make(
            "rs_gym/intersection-v0",
            config={"scenario": "truck_obstruction", "observation_flatten": True},
        )
    ids = env.unwrapped.agents
    for row_ids, match in [
        (["ego", "car", "truck", None, None, None, None], r"row 3 .* is None but present"),
        (["ego", "car", "truck", "x"], "does not split into 4 agent rows"),
        (["ego", None, "truck"], r"row 1 .* is None but present"),
    ]:
        wrapper = RiskShadowingObservation(
            env, agents=ids, row_ids=lambda r=row_ids: r, ego_behaviour="constant_speed"
        )
        with pytest.raises(ValueError, match=match):
            wrapper.reset(seed=0)
    right = RiskShadowingObservation(
        env, agents=ids, row_ids=lambda: ["ego", "car", "truck"], ego_behaviour="constant_speed"
    )
    obs, _ = right.reset(seed=0)
    assert obs.shape == (21,)
