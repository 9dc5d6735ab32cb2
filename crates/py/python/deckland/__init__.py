"""deckland from Python: land a multirotor on a moving ship deck with a camera and an IMU.

    >>> import deckland
    >>> run = deckland.land(deckland.Scenario.builtin("paper-vision"))
    >>> run.summary["landed"], run.trajectory["height_m"][-1]

`deckland.control.PaperLaw` is the paper's law as a Python controller for an externally flown
`Simulation` (`run_until(t_s, controller)`); `deckland.campaign.run` runs a campaign here or on
a Ray cluster into the files `deckland campaign` writes.

With Gymnasium installed, importing deckland registers `deckland/DeckLanding-v0`
(`deckland.gym.DeckLandingEnv`).

Frames and units are the simulator's: world NED (north, east, down), body FRD (forward, right,
down), SI units, times in seconds. Errors are exceptions carrying the command line's messages:
`ValueError` for bad input, `RuntimeError` for a failed simulation.
"""

from typing import Any, Dict, NamedTuple

import numpy as np

from ._deckland import Campaign, Scenario, Simulation, __version__
from ._deckland import land as _land

__all__ = ["Campaign", "Landing", "Scenario", "Simulation", "land", "__version__"]


class Landing(NamedTuple):
    """A finished run: `summary` as summary.json has it, `trajectory` as trajectory.csv's
    columns (name -> float64 array, one value per control tick)."""

    summary: Dict[str, Any]
    trajectory: Dict[str, np.ndarray]

    def dataframe(self):
        """The trajectory as a pandas DataFrame (needs pandas)."""
        import pandas

        return pandas.DataFrame(self.trajectory)


def _register_gymnasium() -> None:
    """Registers `deckland/DeckLanding-v0` with Gymnasium, if it is installed."""
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:
        return
    if "deckland/DeckLanding-v0" not in registry:
        register(id="deckland/DeckLanding-v0", entry_point="deckland.gym:DeckLandingEnv")


_register_gymnasium()


def land(scenario: Scenario) -> Landing:
    """Runs `scenario` to its end, as `deckland land` does, and returns the landing."""
    summary, trajectory = _land(scenario)
    return Landing(summary, trajectory)
