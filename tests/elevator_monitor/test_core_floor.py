"""Floor core: rides, drift, HVAC transients, a wrong-floor stop, unserved levels, restarts."""

from __future__ import annotations

import numpy as np
import pytest

from services.elevator_monitor.core_floor import FloorMonitor
from services.elevator_monitor.core_floor_chart import FloorChart, TransitionNotAllowed
from services.elevator_monitor.core_floor_params import FloorParams, RideStage

DT = 0.1
PPF = 48.0
LEVELS = {str(i): i for i in range(1, 11)}
SERVED = {"A": frozenset(LEVELS) - {"5"}}  # car A skips level 5


class Rig:
    """Feeds a monitor a scripted ride: pressure = base + drift - PPF * height + noise."""

    def __init__(
        self,
        start="3",
        seed=0,
        drift_pa_s=0.0,
        noise_pa=2.0,
        base=101000.0,
        heights=None,
        params=None,
        ppf_true=PPF,
        temp_c=None,
    ):
        self.ppf_true, self.temp_c = ppf_true, temp_c
        self.heights = heights  # floor id -> height [m] (None: 4 m storeys)
        self.mon = FloorMonitor(
            LEVELS, SERVED, params or FloorParams(pressure_per_floor_pa=PPF), heights
        )
        self.mon.start(start)
        self.t = 0.0
        self.z = float(LEVELS[start])  # car height in floors
        self.rng = np.random.default_rng(seed)
        self.drift, self.noise, self.base = drift_pa_s, noise_pa, base
        self.extra = lambda t: 0.0  # HVAC etc.
        self.door = "closed"
        self.out = []

    def step(self, n=1, task=None):
        for _ in range(n):
            self.t += DT
            ns = int(self.t * 1e9)
            if task is not None and round(self.t / DT) % 5 == 0:
                self.mon.on_task(ns, *task)
            self.mon.on_door(ns, self.door, "A")
            p = (
                self.base
                + self.drift * self.t
                + self.extra(self.t)
                - self.ppf_true / 4.0 * self.height_m()
                + self.rng.normal(0, self.noise)
            )
            self.out.append(self.mon.on_pressure(ns, p, self.temp_c))
        return self.out[-1]

    def height_m(self) -> float:
        if self.heights is None:
            return 4.0 * (self.z - 1)
        lv = sorted(LEVELS.values())
        return float(np.interp(self.z, lv, [self.heights[str(v)] for v in lv]))

    def ride(self, to_level, speed_floors_s=0.35, task=("ride", "", "A")):
        while abs(self.z - to_level) > 1e-9:
            self.z += float(np.clip(to_level - self.z, -speed_floors_s * DT, speed_floors_s * DT))
            self.step(task=task)

    def stop_and_open(self, wait_s=1.0, open_s=4.0, task=("ride", "", "A")):
        self.step(int(wait_s / DT), task)
        self.door = "open"
        est = self.step(int(open_s / DT), task)
        self.door = "closed"
        return est


def test_transitions_are_declared_and_others_refused():
    c = FloorChart()
    assert c.leaf() == "unknown"
    with pytest.raises(TransitionNotAllowed):
        c.send("depart")  # no reference: cannot travel
    for event, leaf in [
        ("anchor", "at_floor"),
        ("depart", "riding"),
        ("halt", "waiting_door"),
        ("door_open", "weighing"),
        ("door_closed", "refused"),
        ("door_open", "weighing"),
        ("confirm", "at_floor"),
        ("lose", "unknown"),
    ]:
        c.send(event)
        assert c.leaf() == leaf, event
    m = FloorMonitor(LEVELS, SERVED, FloorParams())
    with pytest.raises(TransitionNotAllowed):
        m._fire("confirm", "")


def test_initial_floor_is_confirmed_at_start():
    r = Rig("3")
    est = r.step(30)
    assert est.confirmed and est.floor_id == "3" and est.level == 3 and not est.moving
    assert est.reference_pa == pytest.approx(101000 - 2 * PPF, abs=3)


def test_ride_up_four_floors_confirms_on_door_open():
    r = Rig("3")
    r.step(30)
    r.ride(7)
    mid = r.out[-20]
    assert mid.moving and not mid.confirmed and mid.floor_id == ""
    before_door = r.step(15, ("ride", "", "A"))
    assert not before_door.confirmed  # stopped, but no door yet
    est = r.stop_and_open()
    assert est.confirmed and est.floor_id == "7" and est.level == 7
    assert est.confidence > 0.99
    assert est.reference_pa == pytest.approx(101000 - 6 * PPF, abs=3)  # re-anchored at the stop


def test_wrong_floor_stop_is_confirmed_as_the_floor_it_is():
    r = Rig("2")
    r.step(30)
    r.ride(4)
    assert r.stop_and_open().floor_id == "4"  # somebody else's stop
    r.ride(9)
    assert r.stop_and_open().floor_id == "9"


def test_level_the_elevator_does_not_serve_is_rejected():
    r = Rig("3")
    r.step(30)
    r.ride(5)
    est = r.stop_and_open()
    assert not est.confirmed and est.floor_id == ""
    assert "does not serve" in r.mon.reason


def test_between_floors_is_not_confirmed():
    r = Rig("3")
    r.step(30)
    r.ride(4.5)  # the car (or a wrong calibration) puts dp half-way
    est = r.stop_and_open()
    assert (
        not est.confirmed and est.floor_id == "" and "weighing" in r.mon.reason
    )  # 4 or unserved 5: not decisive
    est = r.step(20)  # the door closed undecided: refused, never guessed
    assert not est.confirmed and r.mon.stage == "refused" and "refused" in r.mon.reason


def test_drift_of_500_pa_per_day_over_a_day_of_rides():
    r = Rig("1", drift_pa_s=500 / 86400 * 30)  # thirty times the worst daily drift
    r.step(30)
    rng = np.random.default_rng(1)
    level = 1
    for _ in range(12):
        r.step(int(120 / DT), ("wait_car", str(level), "A"))  # waiting two minutes: ~21 Pa of drift
        target = int(rng.choice([lv for lv in range(1, 11) if lv not in (level, 5)]))
        r.ride(target)
        est = r.stop_and_open()
        assert est.confirmed and est.floor_id == str(target)
        level = target
    # a reference taken once at the start would now be off by many pascals
    assert abs(r.drift * r.t) > 0.5 * PPF


def test_hvac_transients_do_not_move_the_floor():
    r = Rig("6")
    r.extra = lambda t: 14.0 * (10 < t < 25) + 9.0 * (40 < t < 41)  # a step up and a short draft
    est = r.step(int(60 / DT), ("wait_car", "6", "A"))
    assert any(e.moving for e in r.out)  # the fast edges look like motion
    confirmed = [e.floor_id for e in r.out[50:] if e.confirmed]
    assert set(confirmed) == {"6"} and est.confirmed
    # and a ride that ends during a transient still confirms the right floor
    r.extra = lambda t: 12.0 * (t > r.t + 6)
    r.ride(2)
    assert r.stop_and_open(wait_s=2.0).floor_id == "2"


def test_restart_mid_ride_says_unknown_until_it_can_reanchor():
    r = Rig("3")
    r.step(30)
    r.z = 4.2  # the car is moving up past level 4 when the monitor restarts
    fresh = FloorMonitor(LEVELS, SERVED, FloorParams(pressure_per_floor_pa=PPF))
    fresh.start("3")  # the config still names the start floor
    r.mon = fresh
    r.mon.on_task(int(r.t * 1e9), "ride", "3", "A")  # the planner says: riding
    assert r.mon.state == RideStage.UNKNOWN
    r.ride(8)
    est = r.stop_and_open()
    assert all(e.floor_id == "" and not e.confirmed and e.level is None for e in r.out[-80:])
    assert est.floor_id == "" and est.level is None
    # out of the car, the planner knows the floor again: the monitor re-anchors there
    est = r.step(30, ("go_to_destination", "8", "A"))
    assert est.confirmed and est.floor_id == "8"
    r.ride(10)
    assert r.stop_and_open().floor_id == "10"


def test_restart_without_planner_while_moving_says_unknown():
    m = FloorMonitor(LEVELS, SERVED, FloorParams(pressure_per_floor_pa=PPF))
    m.start("3")
    for i in range(60):  # pressure falling 15 Pa/s from the first sample: the car is moving
        est = m.on_pressure(int(i * DT * 1e9), 100800 - 15.0 * i * DT)
    assert m.state == RideStage.UNKNOWN and est.floor_id == "" and not est.confirmed


def test_bad_inputs():
    with pytest.raises(ValueError, match="initial_floor"):
        FloorMonitor(LEVELS, SERVED, FloorParams()).start("99")
    with pytest.raises(ValueError):
        FloorMonitor(LEVELS, SERVED, FloorParams(pressure_per_floor_pa=0))
    m = FloorMonitor(LEVELS, SERVED, FloorParams())
    m.start("3")
    assert m.on_pressure(0, float("nan")).floor_id == "3"  # ignored, not a crash


def test_hvac_pulse_at_the_stop_is_confirmed_as_the_right_floor():
    r = Rig("2", seed=3)
    r.step(int(60 / DT), ("wait_car", "2", "A"))
    t_pulse = (
        r.t + 8.0
    )  # an 11 Pa HVAC pulse begins near the end of the ride and lasts the whole stop
    r.extra = lambda t: 11.0 * (t > t_pulse)
    r.ride(6)
    est = r.stop_and_open(open_s=4.0)
    assert est.confirmed and est.floor_id == "6"
    # a pulse edge *inside* the door-open interval (the car cannot move with its door open)
    t_off = r.t + 20.0
    r.extra = lambda t: (
        11.0 * (t_pulse < t < t_off)
    )  # the pulse ends while the robot waits at floor 6
    r.step(int(90 / DT), ("wait_car", "6", "A"))
    r.extra = lambda t: 0.0
    r.ride(8)
    t_edge = r.t + 2.2
    r.extra = lambda t: -12.0 * (t > t_edge)
    est = r.stop_and_open(open_s=5.0)
    assert est.confirmed and est.floor_id == "8"
    assert all(
        e.state != "riding" for e in r.out[-45:]
    )  # the edge with the door open is no departure


def test_pulse_on_at_departure_that_ends_in_the_ride_is_explained_by_the_baseline():
    r = Rig("3", seed=4)
    r.step(int(120 / DT), ("wait_car", "3", "A"))  # two minutes of baseline
    t_on = r.t
    r.extra = lambda t: (
        12.0 * (t_on < t < t_on + 15.0)
    )  # on for the last seconds at floor 3, ends mid-ride
    r.step(int(8 / DT), ("wait_car", "3", "A"))
    r.ride(4)
    est = r.stop_and_open(open_s=4.0)
    assert est.confirmed and est.floor_id == "4"
    assert r.mon.best[0].floor_id == "4" and r.mon.best[0].posterior > 0.999


def test_ambiguous_stop_is_refused_and_the_next_one_still_confirms():
    r = Rig("2", seed=5)
    r.step(int(30 / DT), ("wait_car", "2", "A"))
    r.ride(3.5)  # half-way (a stuck car, or a model failure): two floors explain it equally
    est = r.stop_and_open(open_s=6.0)
    assert not est.confirmed and est.floor_id == "" and r.mon.best[0].posterior < 0.9
    r.step(10)
    assert r.mon.stage == "refused" and "refused" in r.mon.reason
    r.step(int(60 / DT))  # standing a minute: still refused, and the evidence kept is bounded
    assert r.mon.stage == "refused" and not r.out[-1].confirmed and len(r.mon._stop_p) <= 31 / DT
    r.ride(7)  # the reference is still the one from floor 2
    est = r.stop_and_open()
    assert est.confirmed and est.floor_id == "7"


def test_storeys_of_their_own_heights_from_the_building_file():
    heights = {
        "1": 0.0,
        "2": 6.0,
        "3": 9.5,
        "4": 13.0,
        "5": 16.5,
        "6": 20.0,
        "7": 23.5,
        "8": 27.0,
        "9": 30.5,
        "10": 34.0,
    }
    r = Rig("1", seed=6, heights=heights)
    r.step(int(30 / DT), ("wait_car", "1", "A"))
    r.ride(2)  # a 6 m lobby storey: 72 Pa, 1.5 "uniform" floors
    est = r.stop_and_open()
    assert est.confirmed and est.floor_id == "2"
    r.ride(9)
    assert r.stop_and_open().floor_id == "9"
    # without the heights the same lobby ride is not a whole number of 4 m storeys: refused
    u = Rig("1", seed=6, heights=None)
    u.heights = heights  # the car moves by the true heights; the monitor assumes 4 m storeys
    u.step(int(30 / DT), ("wait_car", "1", "A"))
    u.ride(2)
    assert not u.stop_and_open().confirmed


def test_pa_per_metre_is_refined_from_confirmed_rides():
    params = FloorParams(pressure_per_floor_pa=PPF * 1.03)  # calibrated 3 % high
    r = Rig("1", seed=7, params=params)
    r.step(int(30 / DT), ("wait_car", "1", "A"))
    k0 = r.mon.k_pa_m
    for target in (4, 1, 6, 2, 9, 3, 10, 1):
        r.step(int(20 / DT), ("wait_car", str(int(round(r.z))), "A"))
        r.ride(target)
        est = r.stop_and_open()
        assert est.confirmed and est.floor_id == str(target)
    assert abs(r.mon.k_pa_m - PPF / 4) < 0.4 * abs(k0 - PPF / 4)
    assert r.mon.k_sd < params.pa_per_m_sd


def test_a_long_still_stop_with_the_door_hidden_is_confirmed():
    r = Rig("3", seed=8)
    r.step(int(30 / DT), ("wait_car", "3", "A"))
    r.ride(6)
    r.door = "unknown"  # riders stand between the lidar and the door: never seen open
    r.step(int(3 / DT), ("ride", "", "A"))
    assert not r.out[-1].confirmed
    est = r.step(int(6 / DT), ("ride", "", "A"))
    assert (
        est.confirmed and est.floor_id == "6" and "door not seen" in r.mon.reason
    )  # ... but still for long
    # a door seen *closed* is no stop: a car (or a robot that walked out) standing still is not
    # confirmed
    c = Rig("3", seed=8)
    c.step(int(30 / DT), ("wait_car", "3", "A"))
    c.ride(6)
    assert not c.step(int(20 / DT), ("ride", "", "A")).confirmed and c.mon.stage == "waiting_door"


def test_pa_per_metre_follows_the_air_density_of_pressure_and_temperature():
    # a building at 85 kPa (1500 m up): the air is 16 % thinner than where the monitor was
    # calibrated
    thin = PPF * 85000.0 / 101325.0
    r = Rig("1", seed=9, base=85000.0, ppf_true=thin)
    r.step(int(30 / DT), ("wait_car", "1", "A"))
    r.ride(9)  # 8 storeys: 54 Pa (more than a floor) less than at sea level
    est = r.stop_and_open()
    assert est.confirmed and est.floor_id == "9"
    # the sea-level Pa taken as if it held at 85 kPa (no scaling): off by more than a storey,
    # never confirmed as 9
    fixed = Rig(
        "1",
        seed=9,
        base=85000.0,
        ppf_true=thin,
        params=FloorParams(pressure_per_floor_pa=PPF, calibration_pressure_pa=85000.0),
    )
    fixed.step(int(30 / DT), ("wait_car", "1", "A"))
    fixed.ride(9)
    assert fixed.stop_and_open().floor_id != "9"
    # warm air (the sensor reads 36 C, calibrated at 21 C): 5 % thinner; compensated from
    # Pressure.temperature_c
    warm = PPF * 101000.0 / 101325.0 * (21 + 273.15) / (36 + 273.15)
    w = Rig("1", seed=10, ppf_true=warm, temp_c=36.0)
    w.step(int(30 / DT), ("wait_car", "1", "A"))
    w.ride(10)
    assert w.stop_and_open().floor_id == "10"
