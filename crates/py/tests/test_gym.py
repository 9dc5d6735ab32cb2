"""The Gymnasium environment: Gymnasium's own checker, determinism, vector environments, a
hand-written controller that lands, and bad actions."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import deckland  # noqa: E402  (registers the environment)
from deckland.gym import DeckLandingEnv  # noqa: E402

SHORT = {"duration_s": 3.0}


def test_gymnasiums_checker_passes():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("deckland/DeckLanding-v0", overrides=SHORT)
    check_env(env.unwrapped, skip_render_check=True)


def test_the_same_seed_gives_the_same_episode():
    def episode(seed):
        env = DeckLandingEnv(overrides=SHORT)
        obs, _ = env.reset(seed=seed)
        actions = np.random.default_rng(0).uniform(-1, 1, size=(60, 3))
        observations = [obs]
        for a in actions:
            obs, reward, terminated, truncated, _ = env.step(a)
            observations.append(obs)
            if terminated or truncated:
                break
        return np.array(observations)

    a, b = episode(7), episode(7)
    np.testing.assert_array_equal(a, b)
    assert a.shape[1] == 17 and np.all(a[5:, 10] == 1.0), "the target is seen after a few frames"


def test_image_observations_downscaled_and_grey():
    env = DeckLandingEnv(observation="image", grey=True, image_scale=4, overrides=SHORT)
    assert env.observation_space.shape == (120, 160, 1)
    obs, _ = env.reset(seed=1)
    for _ in range(10):
        obs, *_ = env.step(np.zeros(3))
    assert obs.shape == (120, 160, 1) and obs.dtype == np.uint8 and obs.std() > 5


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_vector_environments(vector):
    # "deckland:" makes a fresh worker process import deckland (which registers the id).
    make = lambda: gymnasium.make("deckland:deckland/DeckLanding-v0", overrides=SHORT)  # noqa: E731
    if vector == "sync":
        envs = gymnasium.vector.SyncVectorEnv([make, make])
    else:
        # Worker processes started fresh: a forked child inherits the parent's thread pools
        # without their threads.
        envs = gymnasium.vector.AsyncVectorEnv([make, make], context="spawn")
    obs, _ = envs.reset(seed=[3, 3])
    assert obs.shape == (2, 17)
    for _ in range(20):
        obs, reward, terminated, truncated, _ = envs.step(np.zeros((2, 3), dtype=np.float32))
    # The same seed in both: the same observations.
    np.testing.assert_array_equal(obs[0], obs[1])
    envs.close()


def test_a_hand_written_controller_lands_and_is_rewarded():
    # A proportional descent on the true state is not the agent's view, but it shows the
    # episode's end: the cut at contact, the outcome, the landing bonus.
    env = DeckLandingEnv(scenario="paper-oscillating")
    env.reset(seed=1)
    total, info, terminated, truncated = 0.0, {}, False, False
    while not (terminated or truncated):
        state = env.unwrapped._sim.state()
        error = state["deck_position_m"] - state["position_m"]
        velocity = state["velocity_mps"] - state["deck_velocity_mps"]
        target_down = min(0.5, 0.3 * max(error[2], 0.0) + 0.1)
        command = np.array([
            1.0 * error[0] - 1.5 * velocity[0],
            1.0 * error[1] - 1.5 * velocity[1],
            2.0 * (target_down - velocity[2]),
        ])
        _, reward, terminated, truncated, info = env.step(command)
        total += reward
    assert terminated and info["outcome"] == "landed", info
    assert total > 50.0, total
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3))


def test_bad_actions_are_value_errors():
    env = DeckLandingEnv(overrides=SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="observation"):
        DeckLandingEnv(observation="pixels")


def test_a_campaign_randomises_each_reset_and_the_seed_reproduces_it():
    def first_observations(env, seed):
        obs, info = env.reset(seed=seed)
        start = env.unwrapped._sim.state()["position_m"]
        return info["campaign_run"], start, obs

    env = DeckLandingEnv(campaign="paper-robustness", overrides=SHORT)
    runs = set()
    for seed in range(6):
        run, start, obs = first_observations(env, seed)
        again = first_observations(env, seed)
        assert again[0] == run
        np.testing.assert_array_equal(again[1], start)
        np.testing.assert_array_equal(again[2], obs)
        # The run's own scenario starts where the episode started.
        scenario = deckland.Campaign("paper-robustness").scenario(run).with_overrides(SHORT)
        np.testing.assert_array_equal(deckland.Simulation(scenario).state()["position_m"], start)
        runs.add(run)
    assert len(runs) >= 4, f"six seeds drew runs {runs}"
    # A Campaign object works too, also in a fresh worker process (it pickles).
    campaign = deckland.Campaign("paper-robustness", runs=50)
    make = lambda: gymnasium.make("deckland:deckland/DeckLanding-v0", campaign=campaign,  # noqa: E731
                                  overrides=SHORT)
    envs = gymnasium.vector.AsyncVectorEnv([make, make], context="spawn")
    obs, info = envs.reset(seed=[11, 11])
    np.testing.assert_array_equal(obs[0], obs[1])
    assert info["campaign_run"][0] == info["campaign_run"][1] < 50
    envs.close()
    with pytest.raises(ValueError, match="not both"):
        DeckLandingEnv(scenario="paper-vision", campaign="paper-robustness")
