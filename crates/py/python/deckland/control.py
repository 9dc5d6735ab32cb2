"""Controllers for `Simulation.run_until(t_s, controller)` (an externally flown simulation).

`PaperLaw` is the paper's landing law written in NumPy, on the inputs the flight stack gives
each control tick: what a hand-written or learned controller replaces. Frames: the features
(q, W, eta) are in body FRD; the command is turned into world NED with the autopilot's attitude.

    (1/m)F = -k1 pi_eta (k2 W - q) + eta k3 (w_d - eta . W),   pi_eta = I - eta eta^T
"""

from typing import Any, Dict, Optional, Union

import numpy as np

from ._deckland import Scenario

Command = Union[None, str, np.ndarray]


def world_from_body(attitude_wxyz: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = attitude_wxyz
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class PaperLaw:
    """The paper's law with constant gains, cutting the motors when the measured height falls
    to `cut_height_m` (None: never; the caller cuts). Before the landing phase, or with no
    features yet, it returns None (the last command is kept)."""

    def __init__(
        self,
        k1_mps2: float,
        k2_s: float,
        k3_mps: float,
        w_d_per_s: float,
        cut_height_m: Optional[float] = None,
    ):
        self.k1_mps2 = float(k1_mps2)
        self.k2_s = float(k2_s)
        self.k3_mps = float(k3_mps)
        self.w_d_per_s = float(w_d_per_s)
        self.cut_height_m = cut_height_m

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "PaperLaw":
        """The scenario's gains and cut height."""
        return cls(**scenario.gains, cut_height_m=scenario.cut_height_m)

    def acceleration_in_body(self, features: Dict[str, Any]) -> np.ndarray:
        """The commanded (1/m)F in body axes (m/s^2)."""
        eta = np.asarray(features["eta"])
        w = np.asarray(features["w_per_s"])
        q = np.asarray(features["q"])
        tangential = np.eye(3) - np.outer(eta, eta)
        lateral = -(tangential @ (w * self.k2_s - q)) * self.k1_mps2
        return lateral + eta * (self.k3_mps * (self.w_d_per_s - eta @ w))

    def __call__(self, tick: Dict[str, Any]) -> Command:
        features = tick["features"]
        if tick["phase"] != "land" or features is None:
            return None
        height = features["height_m"]
        if self.cut_height_m is not None and height is not None and height <= self.cut_height_m:
            return "cut"
        return world_from_body(tick["attitude_wxyz"]) @ self.acceleration_in_body(features)
