"""highway-env's own env tests, adapted to the rs-gym ids, plus gymnasium's conventions.

Adapted from HighwayEnv's ``tests/envs/test_gym.py`` (``test_highway_api``,
``test_env_step``, ``test_env_reset_options``, ``test_env_vectorization__info_dtype_is_float``),
``tests/graphics/test_render.py`` and ``test_gym_render_mode.py`` (render shapes and modes)
and ``tests/envs/test_multiprocessing.py`` (the ``module:env_id`` syntax in a spawned process).
Differences that our environments document are said where they appear.
"""

from __future__ import annotations

import copy
import multiprocessing as mp
import pickle
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rs_gym  # noqa: F401  (registers the environments)

ENV_IDS = ["rs_gym/intersection-v0", "rs_gym/following-v0", "rs_gym/intersection-dense-v0"]
# highway-env tests that do not apply to the dense env, with the reason (strict: they must
# keep failing for that reason, or the mark goes)
DENSE_LANES = pytest.param(
    "rs_gym/intersection-dense-v0",
    marks=pytest.mark.xfail(
        strict=True,
        reason="the dense env's routes are sampled once per process on its own copy of the"
        " network (envs.traffic.flow_tables): a vehicle's lane is an equal lane of another"
        " RoadNetwork object, not env.road.network's",
    ),
)
DENSE_ROWS = pytest.param(
    "rs_gym/intersection-dense-v0",
    marks=pytest.mark.xfail(
        strict=True,
        reason="the dense env's agent_ids are its observation rows, None for an empty row,"
        " not every vehicle of the road",
    ),
)
BASIC_IDS = ENV_IDS[:2]


def make(env_id: str, **kwargs: object) -> gym.Env:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*", category=DeprecationWarning)
        return gym.make(env_id, **kwargs)


def zero(env: gym.Env) -> np.ndarray:
    return np.zeros(env.action_space.shape, env.action_space.dtype)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_highway_api(env_id: str, render_mode: str | None) -> None:
    """gymnasium's checker on the gym.make env, with no warnings but the expected one.

    highway-env skips the render check; ours passes it in rgb_array mode. Unlike stock
    highway-env, our Box spaces are bounded ([-1, 1]), so there are no infinite-bound
    warnings to ignore.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = make(env_id, render_mode=render_mode)
        check_env(env, skip_render_check=render_mode is None)
        env.close()
    for warning in caught:
        message = str(warning.message)
        assert "is different from the unwrapped version" in message, message


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_step(env_id: str) -> None:
    env = make(env_id)
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    assert env.observation_space.contains(obs)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert np.isfinite(reward)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_reset_options(env_id: str) -> None:
    env = make(env_id).unwrapped
    default_duration = type(env).default_config()["duration"]
    assert env.config["duration"] == default_duration
    env.reset(options={"config": {"duration": default_duration * 2}})
    assert env.config["duration"] == default_duration * 2


def test_configure_then_reset() -> None:
    """highway-env's ``env.unwrapped.configure({...}); env.reset()``."""
    env = make("rs_gym/intersection-v0")
    env.unwrapped.configure({"scenario": "crossing", "duration": 3.0})
    _, info = env.reset(seed=0)
    assert env.unwrapped.scenario.name == "crossing"
    assert info["agent_ids"] == ("ego", "car", "truck")
    assert env.unwrapped.road.ego.track.route[0] == ("o1", "ir1", 0)  # west to east


def test_config_writes_before_reset_are_honoured() -> None:
    """highway-env's docs teach ``env.unwrapped.config[key] = value`` followed by ``reset()``."""
    env = make("rs_gym/intersection-v0")
    unwrapped = env.unwrapped
    unwrapped.config["scenario"] = "turning"
    unwrapped.config["observation_flatten"] = True
    obs, info = env.reset(seed=0)
    assert unwrapped.scenario.name == "turning"
    assert obs.shape == (21,) and env.observation_space.shape == (21,)
    assert env.observation_space.contains(obs)
    # a scenario with another number of agents changes the observation space at reset
    unwrapped.config["scenario"] = {
        "name": "alone", "goal": 141.0, "others": [],
        "ego": {"id": "ego", "route": ["o0", "ir0", "il2", "o2"], "start": 80.0, "speed": 8.0},
    }  # fmt: skip
    unwrapped.config["observation_flatten"] = False
    obs, info = env.reset(seed=0)
    assert obs.shape == (1, 7) and env.observation_space.shape == (1, 7)
    assert info["agent_ids"] == ("ego",)


def test_frequencies_written_before_reset_are_honoured() -> None:
    env = make("rs_gym/following-v0")
    env.unwrapped.config["simulation_frequency"] = 40
    env.reset(seed=0)
    ego = env.unwrapped.road.ego
    s0, speed = ego.s, ego.speed
    for _ in range(10):  # 1 s at 10 Hz policy, 40 frames
        env.step(zero(env))
    assert env.unwrapped.time == pytest.approx(1.0)
    assert env.unwrapped.steps == 40
    assert ego.s - s0 == pytest.approx(speed * 1.0, rel=1e-6)  # 15 m in 1 s at 15 m/s
    # an invalid pair is refused at reset instead of covering 10 m in 1 s at 15 m/s
    env.unwrapped.config["simulation_frequency"] = 15
    with pytest.raises(ValueError, match="must divide simulation_frequency"):
        env.reset(seed=0)


def test_config_writes_during_an_episode() -> None:
    """Documented: episode keys apply at the next reset, the other keys at once."""
    env = make("rs_gym/following-v0")
    env.reset(seed=0)
    env.unwrapped.config["scenario"] = "similar_speeds"
    env.unwrapped.config["simulation_frequency"] = 40
    env.unwrapped.config["comfort_reward"] = 0.0
    env.unwrapped.config["progress_reward"] = 0.0
    _, reward, _, _, _ = env.step(zero(env))
    assert env.unwrapped.scenario.name == "strong_brake" and env.unwrapped.steps == 2
    assert reward == 0.0  # the reward weights changed at once
    env.reset(seed=0)
    assert env.unwrapped.scenario.name == "similar_speeds"
    env.step(zero(env))
    assert env.unwrapped.steps == 4


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_render(env_id: str) -> None:
    env = make(env_id, render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    img = env.render()
    assert isinstance(img, np.ndarray)
    assert img.shape == (env.config["screen_height"], env.config["screen_width"], 3)
    # a new screen size written before reset is honoured (the viewer is rebuilt)
    env.config["screen_width"], env.config["screen_height"] = 320, 240
    env.reset(seed=0)
    assert env.render().shape == (240, 320, 3)
    env.close()


def test_render_mode_defaults() -> None:
    env = make("rs_gym/following-v0")
    assert env.unwrapped.config["offscreen_rendering"] is True
    assert env.unwrapped.config["real_time_rendering"] is False
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without specifying any render mode"):
        assert env.render() is None  # gymnasium's warning, as in highway-env
    env.close()
    env = make("rs_gym/following-v0", render_mode="human")
    assert env.unwrapped.config["offscreen_rendering"] is False
    env.close()
    env = make("rs_gym/following-v0", render_mode="human", config={"offscreen_rendering": True})
    env.reset(seed=0)
    assert env.render() is None
    env.close()


def _rollout(env: gym.Env, steps: int) -> list[np.ndarray]:
    return [env.step(np.array([0.3], dtype=np.float32))[0] for _ in range(steps)]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_pickle_and_deepcopy_continue_identically(env_id: str) -> None:
    env = make(env_id, render_mode="rgb_array", config={"randomize": True})
    env.reset(seed=3)
    _rollout(env, 3)
    env.render()  # a viewer exists: deepcopy leaves it out, pickling the env still works
    clone = copy.deepcopy(env)
    restored = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.viewer is None
    expected = _rollout(env, 5)
    for other in (clone, restored):
        np.testing.assert_array_equal(np.array(_rollout(other, 5)), np.array(expected))
        assert other.render().shape == env.render().shape
    env.close()


@pytest.mark.parametrize("env_id", [*BASIC_IDS, DENSE_LANES])
def test_lane_helpers_work(env_id: str) -> None:
    """Our vehicles have lane_index, lane and route, so highway-env's helpers work."""
    env = make(env_id).unwrapped
    env.reset(seed=0)
    ego = env.vehicle
    assert ego is env.road.ego
    for vehicle in env.road.vehicles:
        assert vehicle.lane_index is not None and vehicle.lane is not None
        assert vehicle.lane is env.road.network.get_lane(vehicle.lane_index)
        assert vehicle.route and vehicle.route[0][:2] == vehicle.track.route[0][:2]
        assert vehicle.lane.on_lane(vehicle.position)
    close = env.road.close_vehicles_to(ego, env.PERCEPTION_DISTANCE, see_behind=True)
    assert set(close) == set(env.road.vehicles[1:])
    assert all(np.isfinite(ego.lane_distance_to(v)) for v in close)
    front, _ = env.road.neighbour_vehicles(ego)
    if env_id.endswith("following-v0"):
        assert front.agent_id == "middle"
    # the lane follows the vehicle along its route
    lanes = set()
    for _ in range(60):
        env.step(np.array([1.0], dtype=np.float32))
        lanes.add(ego.lane_index)
    assert ego.lane.on_lane(ego.position)
    if env_id.endswith("intersection-v0"):
        assert len(lanes) >= 2
    with pytest.raises(AttributeError, match="follows the arc length"):
        ego.lane_index = ("a", "b", 0)


@pytest.mark.parametrize("env_id", [*BASIC_IDS, DENSE_ROWS])
def test_simplify(env_id: str) -> None:
    """Documented difference: simplify() keeps every agent, in observation-row order."""
    env = make(env_id).unwrapped
    env.reset(seed=0)
    simple = env.simplify()
    assert simple is not env
    assert [v.agent_id for v in simple.road.vehicles] == list(env.agent_ids)
    obs, *_ = simple.step(np.zeros(1, dtype=np.float32))
    assert obs.shape == env.observation_space.shape


@pytest.mark.parametrize("every_frame", [False, True], ids=["gymnasium", "highway-env"])
def test_record_video(tmp_path: Path, every_frame: bool) -> None:
    """``gymnasium.wrappers.RecordVideo`` on our env, headless (rgb_array, no dummy driver).

    Plain gymnasium records one frame per policy step at ``render_fps`` = the policy
    frequency (10 Hz); highway-env's ``env.unwrapped.set_record_video_wrapper(video)`` records
    every simulation frame (20 Hz). Both play in real time.
    """
    moviepy = pytest.importorskip("moviepy")
    env = make("rs_gym/following-v0", render_mode="rgb_array", config={"duration": 2.0})
    video = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda k: True)
    if every_frame:
        env.unwrapped.set_record_video_wrapper(video)
    video.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = video.step(np.zeros(1, dtype=np.float32))
        done = terminated or truncated
    video.close()
    videos = sorted((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    fps = 20 if every_frame else 10
    assert video.frames_per_sec == fps
    clip = moviepy.VideoFileClip(str(videos[0]))
    try:
        assert clip.fps == fps
        assert clip.duration == pytest.approx(2.0, abs=0.15)  # 2 s episode, real time
        frame = clip.get_frame(1.0)
        assert frame.shape == (200, 800, 3) and frame.std() > 10  # not a black frame
    finally:
        clip.close()


def _thunk(**config: object):
    def _make() -> gym.Env:
        return make("rs_gym/intersection-v0", config=config)

    return _make


def test_env_vectorization_info_dtype_is_float() -> None:
    """highway-env's vector test (durations 2 s and 1 s; our policy_frequency >= 5 Hz)."""
    envs = gym.vector.SyncVectorEnv(
        [_thunk(duration=2.0), _thunk(duration=1.0)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    _, info = envs.reset(seed=0)
    assert np.issubdtype(info["speed"].dtype, np.floating)
    action = np.zeros(envs.action_space.shape, envs.action_space.dtype)
    for _ in range(20):
        _, _, _, truncated, info = envs.step(action)
        assert np.issubdtype(info["speed"].dtype, np.floating)
        if truncated[1]:
            break
    assert truncated[1] and not truncated[0]
    envs.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode: str) -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        envs = gym.make_vec("rs_gym/following-v0", num_envs=2, vectorization_mode=mode)
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2, 3, 7) and envs.single_observation_space.contains(obs[0])
        obs, reward, _, _, _ = envs.step(np.zeros((2, 1), dtype=np.float32))
        assert obs.shape == (2, 3, 7) and reward.shape == (2,)
    finally:
        envs.close()


def _make_in_subprocess(env_id: str, queue: mp.Queue) -> None:
    try:
        env = gym.make(env_id)
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()
        queue.put(("ok", type(env.unwrapped).__name__))
    except Exception as exc:  # pragma: no cover - reported to the parent
        queue.put(("error", f"{type(exc).__name__}: {exc}"))


def test_env_in_spawned_subprocess() -> None:
    """gymnasium's ``module:env_id`` syntax registers the envs in a fresh process."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    process = ctx.Process(target=_make_in_subprocess, args=("rs_gym:rs_gym/intersection-v0", queue))
    process.start()
    process.join(timeout=120)
    assert not queue.empty(), "the subprocess produced no result"
    assert queue.get() == ("ok", "IntersectionEnv")


def test_shadowing_wrapper_on_a_stock_env_names_the_rs_gym_ids() -> None:
    import highway_env  # noqa: F401  (registers the stock ids)

    from rs_gym.wrappers import RiskShadowingObservation

    with pytest.raises(ValueError, match=r"highway_env\.envs.*'rs_gym/intersection-v0'"):
        RiskShadowingObservation(make("intersection-v0"))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_change_vehicles_is_refused_clearly(env_id: str) -> None:
    """Documented difference: the scripted agents cannot be swapped for highway-env's."""
    env = make(env_id).unwrapped
    env.reset(seed=0)
    with pytest.raises(NotImplementedError, match="scripted vehicles on their routes"):
        env.change_vehicles("highway_env.vehicle.behavior.IDMVehicle")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_arrival_and_collision_are_paid_once(env_id: str) -> None:
    """A step() after the episode ended (without reset) pays neither again (issue 32)."""
    env = make(env_id).unwrapped
    env.reset(seed=0)
    full = np.ones(env.action_space.shape, env.action_space.dtype)
    terminated = False
    for _ in range(2000):
        _, _, terminated, truncated, info = env.step(full)
        if terminated or truncated:
            break
    assert terminated
    events = info["rewards"]["arrival_reward"] + info["rewards"]["collision_reward"]
    assert events == 1.0  # paid on the step it happened
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        *_, after = env.step(full)
    assert after["rewards"]["arrival_reward"] == 0.0
    assert after["rewards"]["collision_reward"] == 0.0
    _, fresh = env.reset(seed=1)  # nor does the next episode's reset report them
    assert fresh["rewards"]["arrival_reward"] == fresh["rewards"]["collision_reward"] == 0.0


def test_a_bad_render_mode_or_reset_option_is_named() -> None:
    with pytest.raises(ValueError, match="unknown render_mode 'foo'"):
        make("rs_gym/intersection-v0", render_mode="foo")
    env = make("rs_gym/intersection-v0")
    for bad in ("garbage", {"confi": {}}):
        with pytest.raises(ValueError, match="options must be None or a dict"):
            env.reset(options=bad)
