"""The AMCL filter: KLD bound, motion thresholds, errors, convergence from a wrong pose (GDC floor
3), recovery after a kidnap and global localisation (a small asymmetric room)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.nav.bench.localization_sim import (
    DriftingOdometry,
    ScanSimulator,
    drive_route,
    plan_route,
    room_grid,
)
from services.nav.core_amcl import Amcl, AmclError, AmclParams, kld_limit
from services.nav.core_floor_switch import pose_error
from shared.building import load_building

RES = 0.05


def drive(
    amcl: Amcl,
    sim: ScanSimulator,
    truth: np.ndarray,
    rng: np.random.Generator,
    odom: DriftingOdometry | None = None,
):
    """Feed the filter a true trajectory; returns (odometry, errors per step [(m, rad)])."""
    odom = odom or DriftingOdometry()
    errs = []
    prev = truth[0]
    for k, p in enumerate(truth):
        if k:
            odom.step(
                math.hypot(p[0] - prev[0], p[1] - prev[1]),
                float((p[2] - prev[2] + math.pi) % (2 * math.pi) - math.pi),
                rng,
            )
        prev = p
        r, a = sim.scan(tuple(p), rng)
        amcl.update(odom.pose, r, a, sim.lidar.mount_xyyaw, sim.lidar.range_max_m)
        errs.append(pose_error(amcl.estimate()[0], p))
    return odom, errs


def room_loop(start: tuple[float, float], laps: int = 1) -> np.ndarray:
    g = room_grid()
    wps = [
        start,
        (5.5, 2.0),
        (10.5, 4.0),
        (8.5, 6.5),
        (5.5, 4.0),
        (1.5, 6.5),
        (1.0, 1.0),
    ] * laps + [start]
    return drive_route(plan_route(g, RES, (0.0, 0.0), wps, clearance_m=0.35, cell_m=0.2), 0.0)


def test_kld_limit_hand_computed() -> None:
    cfg = AmclParams(min_particles=1, max_particles=100000)  # kld_err 0.05, kld_z 0.99
    # k = 11: b = 2/90, x = 1 - b + sqrt(b) * 0.99 = 1.125358,
    # n = ceil(10 / 0.1 * x^3) = ceil(142.52) = 143
    np.testing.assert_array_equal(kld_limit([1, 2, 11, 101], cfg), [100000, 20, 143, 1140])
    clamped = AmclParams(min_particles=500, max_particles=1000)
    np.testing.assert_array_equal(kld_limit([2, 11, 101, 1000], clamped), [500, 500, 1000, 1000])


def test_config_is_validated() -> None:
    with pytest.raises(ValueError, match="min_particles"):
        AmclParams(min_particles=10, max_particles=5)
    with pytest.raises(ValueError, match="sigma_hit_m"):
        AmclParams(sigma_hit_m=0.0)
    with pytest.raises(ValueError, match="alpha3"):
        AmclParams(alpha3=float("nan"))


def test_errors_name_the_problem() -> None:
    a = Amcl(AmclParams(), np.random.default_rng(0))
    with pytest.raises(AmclError, match="set_map"):
        a.initialize((0, 0, 0), np.eye(3))
    with pytest.raises(AmclError, match="2-D"):
        a.set_map(np.zeros(10, np.int8), RES, (0, 0), "1")
    with pytest.raises(AmclError, match="no free cell"):
        a.set_map(np.full((10, 10), 100, np.int8), RES, (0, 0), "1")
    a.set_map(room_grid(), RES, (0.0, 0.0), "1")
    with pytest.raises(AmclError, match="not initialised"):
        a.update((0, 0, 0), np.ones(10), np.zeros(10), (0, 0, 0), 10.0)
    with pytest.raises(AmclError, match="positive semi-definite"):
        a.initialize((1, 1, 0), -np.eye(3))
    a.initialize((6.0, 4.0, 0.0), np.diag([0.01, 0.01, 0.01]))
    with pytest.raises(AmclError, match="differ in length"):
        a.update((0, 0, 0), np.ones(10), np.zeros(9), (0, 0, 0), 10.0)
    with pytest.raises(AmclError, match="odometry"):
        a.update((0, float("nan"), 0), np.ones(10), np.zeros(10), (0, 0, 0), 10.0)


def test_updates_run_on_motion_thresholds_and_estimate_follows_odometry() -> None:
    rng = np.random.default_rng(3)
    g = room_grid()
    sim = ScanSimulator(g, RES, (0.0, 0.0))
    a = Amcl(AmclParams(), rng)
    a.set_map(g, RES, (0.0, 0.0), "1")
    a.initialize((6.0, 4.0, 0.0), np.diag([0.05**2, 0.05**2, 0.02**2]))
    r, ang = sim.scan((6.0, 4.0, 0.0), rng)
    mount, rmax = sim.lidar.mount_xyyaw, sim.lidar.range_max_m
    assert a.update((0.0, 0.0, 0.0), r, ang, mount, rmax)  # first scan after initialisation
    assert len(a.poses) < 3000  # KLD shrank the initial max_particles cloud
    est0 = a.estimate()[0]
    assert not a.update((0.15, 0.0, 0.0), r, ang, mount, rmax)  # 0.15 m < 0.2 m
    assert not a.update((0.15, 0.0, 0.15), r, ang, mount, rmax)  # 0.15 rad < 0.2 rad
    est = a.estimate()[0]  # carried forward by odometry: 0.15 m ahead, 0.15 rad turned
    assert est[0] - est0[0] == pytest.approx(0.15 * math.cos(est0[2]), abs=1e-6)
    assert est[2] - est0[2] == pytest.approx(0.15, abs=1e-6)
    assert a.update((0.15, 0.0, 0.21), r, ang, mount, rmax)  # turned past 0.2 rad
    assert a.update((0.36, 0.0, 0.21), r, ang, mount, rmax)  # moved past 0.2 m
    assert a.updates == 3


def test_nomotion_updates_settle_a_wide_cloud_without_moving() -> None:
    rng = np.random.default_rng(4)
    g = room_grid()
    sim = ScanSimulator(g, RES, (0.0, 0.0))
    a = Amcl(AmclParams(), rng)
    a.set_map(g, RES, (0.0, 0.0), "1")
    a.initialize((6.1, 3.9, 0.05), np.diag([0.3**2, 0.3**2, 0.1**2]))  # as after a floor switch
    mount, rmax = sim.lidar.mount_xyyaw, sim.lidar.range_max_m
    spread = []
    for k in range(9):  # standing still at (6, 4, 0): one forced first update, then none ...
        r, ang = sim.scan((6.0, 4.0, 0.0), rng)
        a.update((0.0, 0.0, 0.0), r, ang, mount, rmax)
        if k == 0:
            spread.append(float(np.sqrt(np.trace(a.estimate()[1][:2, :2]))))
    assert a.updates == 1
    a.request_nomotion_update(8)  # ... unless asked for updates without motion
    for _ in range(10):
        r, ang = sim.scan((6.0, 4.0, 0.0), rng)
        a.update((0.0, 0.0, 0.0), r, ang, mount, rmax)
    assert a.updates == 9 and a.nomotion_updates == 0
    (x, y, _), cov, _, converged = a.estimate()
    assert float(np.sqrt(np.trace(cov[:2, :2]))) < spread[0] / 2
    assert math.hypot(x - 6.0, y - 4.0) < 0.1 and converged


def test_same_seed_same_result() -> None:
    def run() -> tuple:
        rng = np.random.default_rng(11)
        g = room_grid()
        sim = ScanSimulator(g, RES, (0.0, 0.0))
        a = Amcl(AmclParams(), rng)
        a.set_map(g, RES, (0.0, 0.0), "1")
        truth = room_loop((1.0, 1.0))[:60]
        a.initialize(tuple(truth[0]), np.diag([0.1, 0.1, 0.05]))
        drive(a, sim, truth, rng)
        return a.estimate()[0]

    assert run() == run()


def test_converges_from_a_wrong_initial_pose_on_gdc(gdc_building) -> None:
    b = load_building(gdc_building)
    m = b.load_map("3")
    locs = b.floor("3").locations
    rng = np.random.default_rng(5)
    route = plan_route(
        m.grid, m.resolution_m, m.origin[:2], [locs["200"][:2], locs["500"][:2]], clearance_m=0.3
    )
    truth = drive_route(route, locs["200"][2])[:250]  # about 12 m
    a = Amcl(AmclParams(), rng)
    a.set_map(m.grid, m.resolution_m, m.origin[:2], "3")
    x, y, yaw = truth[0]
    a.initialize((x + 0.5, y - 0.4, yaw + 0.15), np.diag([0.5**2, 0.5**2, 0.25**2]))
    assert pose_error(a.estimate()[0], truth[0])[0] > 0.3
    _, errs = drive(a, ScanSimulator(m.grid, m.resolution_m, m.origin[:2]), truth, rng)
    late = np.array(errs[-100:])
    assert late[:, 0].max() < 0.15
    assert late[:, 1].max() < math.radians(4)
    assert a.estimate()[3]  # converged


def _kidnap(config: AmclParams) -> np.ndarray:
    """Errors per step after carrying the converged robot 10 m away."""
    rng = np.random.default_rng(2)
    g = room_grid()
    sim = ScanSimulator(g, RES, (0.0, 0.0))
    a = Amcl(config, rng)
    a.set_map(g, RES, (0.0, 0.0), "1")
    before = room_loop((1.0, 1.0))[:80]
    a.initialize(tuple(before[0]), np.diag([0.05, 0.05, 0.02]))
    odom, errs = drive(a, sim, before, rng)
    assert errs[-1][0] < 0.1
    after = room_loop((10.5, 6.5), laps=3)  # carried 10 m away while odometry saw nothing
    assert pose_error(a.estimate()[0], after[0])[0] > 5.0
    _, errs = drive(a, sim, after, rng, odom)
    return np.array(errs)


def test_recovers_from_a_kidnap_with_augmented_mcl() -> None:
    e = _kidnap(AmclParams())
    ok = np.flatnonzero((e[:, 0] < 0.15) & (e[:, 1] < 0.1))
    assert len(ok) and e[ok[0] :, 0].max() < 0.3, "did not relocalise after the kidnap"
    assert e[-50:, 0].max() < 0.15


def test_without_recovery_the_kidnapped_filter_stays_lost() -> None:
    e = _kidnap(AmclParams(recovery_alpha_slow=0.0, recovery_alpha_fast=0.0))
    assert e[-50:, 0].min() > 1.0


def test_global_localisation_in_a_room() -> None:
    rng = np.random.default_rng(4)
    g = room_grid()
    sim = ScanSimulator(g, RES, (0.0, 0.0))
    a = Amcl(AmclParams(), rng)
    a.set_map(g, RES, (0.0, 0.0), "1")
    a.initialize_global()
    assert len(a.poses) == 3000
    spread = a.poses[:, :2].std(axis=0)
    assert spread[0] > 2.5 and spread[1] > 1.5  # uniform over the room's free space
    truth = room_loop((1.0, 1.0), laps=2)
    _, errs = drive(a, sim, truth, rng)
    e = np.array(errs)
    assert e[-50:, 0].max() < 0.15
    assert e[-50:, 1].max() < 0.1


def test_after_a_restart_the_spread_cloud_settles_on_the_true_pose_standing_still(
    gdc_building,
) -> None:
    """nav restarts from a pose saved up to 1 s before it died, and the base coasted on: here
    0.5 m and 50 degrees off. Spread by the restart sigmas, the cloud settles on the truth in
    ``restart_settle_updates`` updates without the robot moving."""
    from services.nav.config import NavConfig

    cfg = NavConfig()
    b = load_building(gdc_building)
    m = b.load_map("3")
    truth = b.floor("3").locations["200"]
    rng = np.random.default_rng(7)
    sim = ScanSimulator(m.grid, m.resolution_m, m.origin[:2])
    a = Amcl(AmclParams(), rng)
    a.set_map(m.grid, m.resolution_m, m.origin[:2], "3")
    saved = (truth[0] + 0.05, truth[1] + 0.5, truth[2] + math.radians(50))
    s2, y2 = cfg.restart_sigma_xy_m**2, cfg.restart_sigma_yaw_rad**2
    a.initialize(saved, np.diag([0.01 + s2, 0.01 + s2, 0.003 + y2]))
    a.request_nomotion_update(cfg.restart_settle_updates)
    mount, rmax = sim.lidar.mount_xyyaw, sim.lidar.range_max_m
    for _ in range(cfg.restart_settle_updates):
        r, ang = sim.scan(truth, rng)
        a.update((0.0, 0.0, 0.0), r, ang, mount, rmax)
    dist, dyaw = pose_error(a.estimate()[0], truth)
    assert dist < 0.15 and dyaw < math.radians(5)
