#!/usr/bin/env python3
"""Speed of the Python API on one core (a benchmark, not a test): the Python overhead of a
`Simulation.step()`, and Gymnasium environment steps per second in the features mode and the
image mode (640 x 480, and downscaled by 4).

Build the extension optimised first (`pip install ./crates/py`, or `maturin develop --release`
in crates/py), then run `taskset -c 0 python crates/py/benches/bench_env.py`. Each figure is
the best of `--repeats` timed runs.

- step overhead: the time of `sim.step()` from Python minus the same steps run inside Rust by
  `sim.run_until` (per physics step, microseconds);
- env overhead: `env.step` in the features mode against the same control ticks flown through
  the bare `Simulation` (microseconds per step);
- env steps/s: `env.step(zeros)` on paper-vision (the camera in the loop), and the real-time
  factor it gives (one env step is one control tick, 1/150 s).
"""

import argparse
import time

import numpy as np

import deckland
from deckland.gym import DeckLandingEnv


def best(repeats, fn):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        n = fn()
        times.append((time.perf_counter() - start) / n)
    return min(times)


def step_overhead_us(repeats):
    scenario = deckland.Scenario.builtin("paper-oscillating").with_overrides({"duration_s": 30.0})

    def from_python():
        sim = deckland.Simulation(scenario)
        sim.run_until(1.0)
        n = 0
        while n < 5000 and sim.step():
            n += 1
        return n

    def in_rust():
        sim = deckland.Simulation(scenario)
        sim.run_until(1.0)
        start_t = sim.time_s
        sim.run_until(start_t + 5.0)  # 5 s at 1 kHz physics: 5000 steps
        return 5000

    return 1e6 * (best(repeats, from_python) - best(repeats, in_rust)), 1e6 * best(repeats, in_rust)


def env_steps_per_s(repeats, **kwargs):
    env = DeckLandingEnv(scenario="paper-vision", **kwargs)

    def run():
        env.reset(seed=1)
        action = np.zeros(3, dtype=np.float32)
        for _ in range(300):
            env.step(action)
        return 300

    return 1.0 / best(repeats, run)


def env_overhead_us(repeats):
    """The environment's Python per step (features mode): env.step against the same control
    ticks flown through the bare Simulation, on paper-oscillating (ideal features) with its
    frames (an externally flown simulation renders them) at 64 x 48, so the difference is not
    lost in the noise of rendering."""
    small = {"seed": 1, "camera.width_px": 64, "camera.height_px": 48}
    scenario = deckland.Scenario.builtin("paper-oscillating").with_overrides(small)
    env = DeckLandingEnv(scenario="paper-oscillating", overrides=small)

    # Each times its loop only (not the setup), per step; the best of `repeats`.
    def bare():
        sim = deckland.Simulation(scenario, external=True)
        dt = 1.0 / sim.control_hz
        sim.run_until(dt)
        start = time.perf_counter()
        for i in range(300):
            sim.set_acceleration([0.0, 0.0, 0.0])
            sim.run_until(dt * (i + 2))
        return (time.perf_counter() - start) / 300

    def through_env():
        env.reset(seed=1)
        action = np.zeros(3, dtype=np.float32)
        start = time.perf_counter()
        for _ in range(300):
            env.step(action)
        return (time.perf_counter() - start) / 300

    return 1e6 * (min(through_env() for _ in range(repeats)) - min(bare() for _ in range(repeats)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    overhead, physics = step_overhead_us(args.repeats)
    print(f"step(): {overhead:.2f} us of Python overhead per physics step ({physics:.2f} us of physics)")
    print(f"env.step() in the features mode: {env_overhead_us(args.repeats):.0f} us of Python per step over the bare simulation")
    for name, kwargs in [
        ("features", {}),
        ("image 640x480 RGB", {"observation": "image"}),
        ("image 160x120 grey", {"observation": "image", "grey": True, "image_scale": 4}),
    ]:
        rate = env_steps_per_s(args.repeats, **kwargs)
        print(f"env {name}: {rate:.0f} steps/s, {rate / 150:.1f}x real time")


if __name__ == "__main__":
    main()
