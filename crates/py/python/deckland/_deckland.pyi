"""Type stubs of the native module (crates/py/src/lib.rs)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

OverrideValue = Union[bool, int, float, str, Sequence["OverrideValue"]]

class Scenario:
    """A validated scenario: built-in, from a file, with overrides."""

    @staticmethod
    def builtin(name: str) -> "Scenario":
        """A built-in scenario by name (`deckland scenarios` lists them). ValueError if unknown."""
    @staticmethod
    def from_file(path: Union[str, PathLike]) -> "Scenario":
        """A scenario TOML file. ValueError naming the key and line on a bad file."""
    def with_overrides(self, overrides: Dict[str, OverrideValue]) -> "Scenario":
        """This scenario with dotted-key overrides applied, as `--set KEY=VALUE`."""
    @property
    def name(self) -> str: ...
    @property
    def overrides(self) -> List[str]:
        """The overrides applied, as `--set` arguments (a campaign run's own first)."""
    @property
    def gains(self) -> Dict[str, float]:
        """The landing law's gains: k1_mps2, k2_s, k3_mps, w_d_per_s."""
    @property
    def cut_height_m(self) -> Optional[float]:
        """The stack's cut height above the deck (m), None when it cuts on contact."""

class Campaign:
    """A campaign file or built-in (with runs and seed in place of the file's): its runs one
    at a time and the files `deckland campaign` writes. Picklable (it is made again from its
    arguments), so it goes to worker processes and Ray tasks."""

    def __init__(self, campaign: Union[str, PathLike], runs: Optional[int] = None,
                 seed: Optional[int] = None) -> None:
        """ValueError with the command line's message on a bad campaign."""
    @property
    def name(self) -> str: ...
    @property
    def runs(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def inputs(self) -> List[Tuple[str, str]]:
        """The randomised inputs: (scenario key, distribution)."""
    def scenario(self, run: int) -> Scenario:
        """Run `run`'s scenario: its draws and seed applied."""
    def run_one(self, run: int) -> List[Tuple[str, str]]:
        """Runs run `run` with the built-in law: its runs.csv row as (column, value) pairs."""
    def files(self, runs: Sequence[Sequence[Tuple[str, str]]]) -> Tuple[bytes, str]:
        """(runs.csv bytes, stats.json text) of the rows, in any order."""

Tick = Dict[str, Any]
"""What a controller gets each control tick: time_s, phase, attitude_wxyz, position_m,
velocity_mps (or None), features (or None), stack_command, stack_acceleration_mps2."""
Controller = Callable[[Tick], Union[None, str, Sequence[float], npt.NDArray[np.float64]]]

def land(scenario: Scenario) -> Tuple[Dict[str, Any], Dict[str, npt.NDArray[np.float64]]]:
    """Runs the scenario to its end: (summary, trajectory columns)."""

class Simulation:
    """A simulation advanced one physics step at a time."""

    def __init__(self, scenario: Scenario, external: bool = False, frames: bool = False) -> None:
        """With `external=True`, each control tick flies the acceleration given to
        `set_acceleration` instead of the built-in law; with `frames=True` (or external) the
        latest camera frame is kept for `camera_frame`."""
    def step(self, controller: Optional[Controller] = None) -> bool:
        """One physics step; False once the run has ended. RuntimeError after the end."""
    def run_until(self, t_s: float, controller: Optional[Controller] = None) -> bool:
        """Steps until `t_s` seconds or the end; whether it still runs. With `controller`
        (external=True only), each control tick calls it and flies what it returns at that
        tick: a world-NED acceleration (3 floats), "cut", or None (keep the last command).
        ValueError on a bad answer; the controller's own exceptions are raised here."""
    def set_acceleration(self, acceleration_mps2: Sequence[float]) -> None:
        """The acceleration flown from the next control tick (world NED, m/s², kinematic).
        ValueError without `external=True`, with other than 3 components, or non-finite."""
    @property
    def time_s(self) -> float: ...
    @property
    def running(self) -> bool: ...
    @property
    def phase(self) -> str:
        """`hover`, `track`, `land`, `target-lost` or `aborted`."""
    def state(self) -> Dict[str, Any]:
        """The true state: position_m, velocity_mps, attitude_wxyz, rate_radps,
        deck_position_m, deck_velocity_mps, deck_attitude_wxyz, wind_mps, height_m, time_s."""
    def features(self) -> Optional[Dict[str, Any]]:
        """The flight stack's latest measurement: q, w_per_s, eta (body FRD), height_m, time_s."""
    def trajectory(self) -> Dict[str, npt.NDArray[np.float64]]:
        """The telemetry so far, as `land`'s trajectory columns."""
    def camera_frame(self) -> Optional[npt.NDArray[np.uint8]]:
        """The latest frame, H x W x 3 RGB uint8, or None before the first.
        ValueError without `frames=True` or `external=True`."""
    @property
    def camera_frame_time_s(self) -> Optional[float]:
        """The latest frame's stamp (s), or None before the first."""
    def imu(self) -> Optional[Dict[str, Any]]:
        """The latest IMU sample: gyro_radps, specific_force_mps2 (body FRD), time_s."""
    def cut_motors(self) -> None:
        """Cuts the motors from the next control tick, for good (external=True only)."""
    @property
    def cut_height_m(self) -> Optional[float]:
        """The scenario's cut height above the deck (m), None when it cuts on contact."""
    @property
    def touched_deck(self) -> bool: ...
    @property
    def outcome(self) -> Optional[str]:
        """How the run ended (summary.json's `outcome`), None while it runs."""
    @property
    def control_hz(self) -> int:
        """The control ticks' rate (Hz)."""
