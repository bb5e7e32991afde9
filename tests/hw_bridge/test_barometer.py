"""Barometer statistics: the per-floor pressure step over 100 elevator rides spread over days."""

from __future__ import annotations

import numpy as np

from services.hw_bridge.core_elevator import Car
from services.hw_bridge.core_sensors import BarometerModel, Weather
from services.hw_bridge.sim_config import BarometerSim

DT = 0.05  # 20 Hz


def test_per_floor_step_is_48_pa_over_100_rides_across_days():
    rng = np.random.default_rng(11)
    cfg = BarometerSim(temperature_c=15.0)  # rho = 1.225 kg/m^3: 4 m storey = 48.07 Pa
    weather, baro = Weather(cfg, rng), BarometerModel(cfg)
    heights = {str(i): 4.0 * i for i in range(10)}
    car = Car.create("e", heights, 1.5, 1.0, 2.5, 3.0, "0")
    t = 0.0
    steps, p0s = [], []

    def avg(n: int = 40) -> float:
        nonlocal t
        vals = []
        for _ in range(n):
            car.step(DT, t)
            weather.step(DT)
            t += DT
            vals.append(baro.read(weather, t, car.z, rng))
        return float(np.mean(vals))

    for _ in range(100):
        gap = float(rng.uniform(600, 3600))  # idle time between rides: 100 rides span ~3 days
        weather.step(gap)
        t += gap
        a = car.at_floor
        b = str(rng.choice([f for f in heights if f != a]))
        p_a = avg()
        car.press_car(b)
        while car.at_floor != b or car.phase != "open":
            car.step(DT, t)
            weather.step(DT)
            t += DT
        p_b = avg()
        steps.append((p_a - p_b) / (int(b) - int(a)))
        p0s.append(weather.p0(t))
    steps = np.array(steps)
    assert abs(steps.mean() - 48.0) < 3.0, steps.mean()
    assert np.percentile(np.abs(steps - 48.07), 90) < 3.0
    assert t > 2 * 86400 and np.ptp(p0s) > 100.0  # the weather moved by hundreds of Pa meanwhile


def test_noise_sigma_and_door_transient():
    rng = np.random.default_rng(2)
    cfg = BarometerSim(noise_pa=4.0, door_transient_pa=6.0)
    weather, baro = Weather(cfg, rng), BarometerModel(cfg)
    vals = [baro.read(weather, 0.0, 0.0, rng) for _ in range(4000)]
    assert 3.7 < np.std(vals) < 4.3
    quiet = baro.true_pa(weather, 10.0, 0.0)
    baro.door_event(10.0, rng)
    assert 2.9 <= abs(baro.true_pa(weather, 10.0, 0.0) - quiet) <= 6.0
    assert abs(baro.true_pa(weather, 16.0, 0.0) - quiet) < 0.02  # decayed after 6 time constants
