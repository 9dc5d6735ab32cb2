"""The external-controller mode: a Python re-implementation of the paper's law flies the
built-in law's landing, and a controller's bad answers and exceptions are Python errors."""

import math

import numpy as np
import pytest

import deckland
from deckland.control import PaperLaw, world_from_body


def fly(scenario, controller):
    sim = deckland.Simulation(scenario, external=True)
    sim.run_until(1e6, controller)  # past the end: the run stops at its outcome
    return sim


def test_the_paper_law_in_python_flies_the_built_in_landing_within_1e_9():
    scenario = deckland.Scenario.builtin("paper-oscillating")
    law = PaperLaw.from_scenario(scenario)
    assert law.cut_height_m is not None and law.k3_mps == scenario.gains["k3_mps"]
    own = deckland.land(scenario)
    ticks = []

    def controller(tick):
        ticks.append(tick["stack_command"])
        return law(tick)

    sim = fly(scenario, controller)
    assert sim.outcome == own.summary["outcome"] == "landed"
    python = sim.trajectory()
    assert len(python["time_s"]) == len(own.trajectory["time_s"]) > 1000
    for column in ("north_m", "east_m", "down_m", "height_m"):
        error = np.max(np.abs(python[column] - own.trajectory[column]))
        assert error <= 1e-9, f"{column}: {error}"
    # The law flew from the start of the landing phase to the cut.
    assert ticks.count("acceleration") > 1000 and "cut" in ticks


def test_the_tick_carries_the_stacks_inputs_and_command():
    scenario = deckland.Scenario.builtin("paper-oscillating")
    law = PaperLaw.from_scenario(scenario)
    seen = []

    def controller(tick):
        if tick["stack_command"] == "acceleration" and tick["features"] is not None:
            # The stack's own command is what the Python law computes from the same inputs.
            seen.append(np.max(np.abs(law(tick) - tick["stack_acceleration_mps2"])))
        return law(tick)

    sim = deckland.Simulation(scenario, external=True)
    sim.run_until(2.0, controller)
    assert len(seen) > 200 and max(seen) < 1e-12
    R = world_from_body(np.array([math.cos(0.3), 0, 0, math.sin(0.3)]))
    np.testing.assert_allclose(R @ [1, 0, 0], [math.cos(0.6), math.sin(0.6), 0], atol=1e-15)


def test_a_python_controller_can_land_on_its_own_law():
    # A different law: the paper's with a stiffer lateral gain, still a landing.
    scenario = deckland.Scenario.builtin("paper-oscillating")
    gains = dict(scenario.gains, k1_mps2=2 * scenario.gains["k1_mps2"])
    sim = fly(scenario, PaperLaw(**gains, cut_height_m=scenario.cut_height_m))
    assert sim.outcome == "landed"


def test_bad_controllers_raise_and_the_simulation_survives():
    scenario = deckland.Scenario.builtin("paper-oscillating")
    with pytest.raises(ValueError, match="external=True"):
        deckland.Simulation(scenario).run_until(1.0, lambda tick: None)
    sim = deckland.Simulation(scenario, external=True)
    with pytest.raises(ValueError, match="callable"):
        sim.step(42)
    for answer, message in (([1.0, 2.0], "3 components"), ([0.0, math.nan, 0.0], "finite"),
                            ("stop", "string"), ({"a": 1}, "3 floats")):
        with pytest.raises(ValueError, match=message):
            sim.run_until(sim.time_s + 0.1, lambda tick, a=answer: a)

    class Boom(Exception):
        pass

    def raising(tick):
        raise Boom("from the controller")

    with pytest.raises(Boom, match="from the controller"):
        sim.run_until(sim.time_s + 0.1, raising)
    # Still usable: it steps on and flies a good command.
    assert sim.run_until(sim.time_s + 0.1, lambda tick: np.zeros(3))
    assert sim.running and sim.outcome is None
