"""A Gymnasium environment for learning to land: `gymnasium.make("deckland/DeckLanding-v0")`
(registered when `deckland` is imported with Gymnasium installed).

The agent flies the simulated vehicle of a scenario (its sensors, camera, deck and wind as the
scenario says) in place of the built-in landing law: each step it gives an acceleration, which
the autopilot flies for one control tick (1/150 s in the paper's scenarios).

Action: the acceleration in world NED (north, east, down; m/s², kinematic: the autopilot
cancels gravity), a `Box(-max_accel_mps2, max_accel_mps2, (3,), float32)`.

Observation, `observation="features"`: a float32 vector of 17,
`[q (3), W (3), eta (3), height_m, seen, gyro (3), specific_force (3)]`: the flight stack's
latest visual measurement (body FRD; zeros and `seen = 0` before the first), its height (0 when
it has none), and the latest IMU sample (body FRD). `observation="image"`: the latest camera
frame, `H x W x 3` (`grey=True`: `H x W x 1`) `uint8`, downscaled by `image_scale` (an integer,
by averaging blocks).

Reward, per step of `dt` seconds: `-dt` (time) `- 0.5 dt |lateral error|` (m, to the target
centre). At the end: landed, `+100 - 20 |vertical speed at contact| (m/s) - 20 |lateral error
at contact| (m)`; a hard contact, `-50`; a crash (tip-over, off the deck, a collision, a
divergence), `-100`. The episode terminates at the run's outcome. The motors are cut as the
scenario's own stack would: when the true height above the deck falls to its cut height
(`d_cut_m`), or at the first contact for scenarios that cut on contact; the step that cuts
runs the settling to its end. It is truncated at `time_limit_s` (default the scenario's duration).

`reset(seed=...)` runs the scenario with that seed (its noise, gusts and waves), so the same
seed gives the same episode.

Randomised scenarios, `campaign="sea-state-4"` (a campaign file or built-in, or a
`deckland.Campaign`): each reset flies one of the campaign's runs, its index drawn from the
environment's generator (`info["campaign_run"]`), with that run's inputs and seed; `overrides`
apply on top. The same reset seed gives the same run.
"""

from typing import Any, Dict, Optional, Union

import gymnasium
import numpy as np
from gymnasium import spaces

from ._deckland import Campaign, Scenario, Simulation

CRASHES = {"tip-over", "off-deck", "collision", "diverged", "sliding", "unsettled", "aborted"}


class DeckLandingEnv(gymnasium.Env):
    """See the module documentation."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario: Optional[str] = None,
        observation: str = "features",
        grey: bool = False,
        image_scale: int = 1,
        max_accel_mps2: float = 5.0,
        time_limit_s: Optional[float] = None,
        overrides: Optional[Dict[str, Any]] = None,
        render_mode: Optional[str] = None,
        campaign: Union[None, str, Campaign] = None,
    ):
        if observation not in ("features", "image"):
            raise ValueError(f"observation must be 'features' or 'image', not {observation!r}")
        if not (isinstance(image_scale, int) and image_scale >= 1):
            raise ValueError(f"image_scale must be a whole number >= 1, not {image_scale!r}")
        if not (np.isfinite(max_accel_mps2) and max_accel_mps2 > 0):
            raise ValueError(f"max_accel_mps2 must be positive, not {max_accel_mps2!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        if campaign is not None and scenario is not None:
            raise ValueError("give a scenario or a campaign, not both")
        self._overrides = dict(overrides or {})
        self._campaign: Optional[Campaign] = None
        if campaign is not None:
            self._campaign = campaign if isinstance(campaign, Campaign) else Campaign(campaign)
            # Its first run: checks the overrides and sizes the image.
            self._base = self._campaign.scenario(0).with_overrides(self._overrides)
        else:
            scenario = scenario or "paper-vision"
            base = Scenario.from_file(scenario) if scenario.endswith(".toml") else Scenario.builtin(scenario)
            self._base = base.with_overrides(self._overrides)
        self._observation = observation
        self._grey = grey
        self._scale = image_scale
        self.render_mode = render_mode
        self._time_limit_s = time_limit_s
        self.action_space = spaces.Box(-max_accel_mps2, max_accel_mps2, shape=(3,), dtype=np.float32)
        if observation == "features":
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=(17,), dtype=np.float32)
        else:
            probe = Simulation(self._base, external=True)
            probe.run_until(0.2)
            frame = probe.camera_frame()
            if frame is None:
                raise ValueError("the scenario's camera gave no frame in its first 0.2 s")
            height, width = frame.shape[0] // image_scale, frame.shape[1] // image_scale
            channels = 1 if grey else 3
            self.observation_space = spaces.Box(0, 255, shape=(height, width, channels), dtype=np.uint8)
        self._sim: Optional[Simulation] = None
        self._image_cache = None
        self._done = True

    def _image(self) -> np.ndarray:
        frame = self._sim.camera_frame()
        h, w, c = self.observation_space.shape
        if frame is None:
            return np.zeros((h, w, c), dtype=np.uint8)
        # Frames come at the camera's rate, steps at the control rate: convert each frame once.
        stamp_s = self._sim.camera_frame_time_s
        if self._image_cache is not None and self._image_cache[0] == stamp_s:
            return self._image_cache[1]
        image = frame
        if self._scale == 1 and not self._grey:
            observation = image
        else:
            s = self._scale
            pixels = image[: h * s, : w * s].astype(np.uint32)
            if self._grey:
                # ITU-R BT.601 luma in integers, (77 R + 150 G + 29 B) / 256, before the
                # downscale: a third of the pixels to sum.
                pixels = (77 * pixels[..., 0] + 150 * pixels[..., 1] + 29 * pixels[..., 2])[..., None]
                divisor = 256 * s * s
            else:
                divisor = s * s
            if s > 1:
                pixels = pixels.reshape(h, s, w, s, c).sum(axis=(1, 3))
            observation = (pixels // divisor).astype(np.uint8)
        self._image_cache = (stamp_s, observation)
        return observation

    def _features(self) -> np.ndarray:
        obs = np.zeros(17, dtype=np.float64)
        features = self._sim.features()
        if features is not None:
            obs[0:3] = features["q"]
            obs[3:6] = features["w_per_s"]
            obs[6:9] = features["eta"]
            obs[9] = features["height_m"] if features["height_m"] is not None else 0.0
            obs[10] = 1.0
        imu = self._sim.imu()
        if imu is not None:
            obs[11:14] = imu["gyro_radps"]
            obs[14:17] = imu["specific_force_mps2"]
        return obs.astype(np.float32)

    def _obs(self) -> np.ndarray:
        return self._features() if self._observation == "features" else self._image()

    def _lateral_error_m(self, state) -> float:
        return float(np.linalg.norm((state["position_m"] - state["deck_position_m"])[:2]))

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        info: Dict[str, Any] = {}
        scenario = self._base
        if self._campaign is not None:
            run = int(self.np_random.integers(self._campaign.runs))
            scenario = self._campaign.scenario(run).with_overrides(self._overrides)
            info["campaign_run"] = run
        elif seed is not None:
            scenario = scenario.with_overrides({"seed": int(seed)})
        self._sim = Simulation(scenario, external=True)
        self._dt = 1.0 / self._sim.control_hz
        self._limit = self._time_limit_s
        self._contact = None
        self._image_cache = None
        self._done = False
        self._sim.run_until(self._dt)
        info["time_s"] = self._sim.time_s
        return self._obs(), info

    def step(self, action):
        if self._done:
            raise RuntimeError("the episode has ended: call reset() first")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (3,):
            raise ValueError(f"the action must have shape (3,), not {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"the action must be finite, not {action.tolist()}")
        low, high = self.action_space.low, self.action_space.high
        self._sim.set_acceleration(np.clip(action, low, high).tolist())
        start = self._sim.time_s
        running = self._sim.run_until(start + self._dt)
        cut_height = self._sim.cut_height_m
        if running and self._contact is None and (
            self._sim.touched_deck
            or (cut_height is not None and self._sim.state()["height_m"] <= cut_height)
        ):
            state = self._sim.state()
            relative = state["velocity_mps"] - state["deck_velocity_mps"]
            self._contact = (abs(float(relative[2])), self._lateral_error_m(state))
            self._sim.cut_motors()
            # The settling after the cut belongs to this step.
            while self._sim.step():
                pass
            running = False
        state = self._sim.state()
        dt = self._sim.time_s - start
        reward = -dt - 0.5 * dt * self._lateral_error_m(state)
        outcome = self._sim.outcome
        terminated = not running and outcome != "timeout"
        truncated = (not running and outcome == "timeout") or (
            self._limit is not None and self._sim.time_s >= self._limit and not terminated
        )
        if terminated:
            if outcome == "landed":
                speed, lateral = self._contact if self._contact else (0.0, self._lateral_error_m(state))
                reward += 100.0 - 20.0 * speed - 20.0 * lateral
            elif outcome == "hard-contact":
                reward -= 50.0
            elif outcome in CRASHES:
                reward -= 100.0
        self._done = terminated or truncated
        info = {"time_s": self._sim.time_s, "outcome": outcome, "phase": self._sim.phase}
        return self._obs(), float(reward), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array" or self._sim is None:
            return None
        return self._sim.camera_frame()
