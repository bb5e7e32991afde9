"""The simulation file (``deploy/sim/*.yaml``): people, elevator dynamics, sensor noise, pressure
weather, seed and the robot's start. Frozen dataclasses, validated on load; every error names
the file and the field (``ConfigError``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from shared.config import ConfigError, load_config


@dataclass(frozen=True)
class RobotSim:
    start: str = (
        ""  # "floor:location" or "floor:x,y,yaw"; empty = first location of the reference floor
    )
    width_m: float = 0.6
    length_m: float = 0.6
    max_linear_mps: float = 1.0
    max_angular_rps: float = 1.5
    max_linear_accel_mps2: float = 1.0
    max_angular_accel_rps2: float = 3.0


@dataclass(frozen=True)
class PeopleSim:
    per_floor: int = 4  # pedestrians per floor
    on_robot_floor: int = -1  # >= 0 overrides per_floor on the robot's start floor
    speed_mps: tuple[float, float] = (0.8, 1.4)
    pause_s: tuple[float, float] = (3.0, 20.0)  # standing at a location before the next walk
    elevator_fraction: float = 0.25  # share of walks that go to another floor by elevator
    radius_m: float = 0.25  # body radius for avoidance and collisions
    leg_radius_m: float = 0.06
    height_m: tuple[float, float] = (1.55, 1.90)
    stall_s: float = 5.0  # no progress towards its current target this long: the person re-plans


@dataclass(frozen=True)
class ElevatorSim:
    speed_mps: float = 1.5
    accel_mps2: float = 1.0
    door_time_s: tuple[float, float] = (2.0, 3.0)  # time to open or close, drawn per car
    dwell_s: float = 4.0  # door held open after the last person passes
    nudge_after_s: float = 25.0  # a door held open this long closes slowly with a buzzer (nudging)
    nudge_door_time_s: float = 7.0  # how long a nudging door takes to close
    direct_api: bool = False  # accept ElevatorCall on liftnav/building/<b>/elevator/<id>/call
    start_floor: str = ""  # every car starts here (empty: its lowest stop)


@dataclass(frozen=True)
class HelperSim:
    enabled: bool = True  # a person near the robot presses buttons on a HelpRequest
    delay_s: tuple[float, float] = (2.0, 8.0)
    near_m: float = 6.0  # a person this close to the robot can help
    always_present: bool = (
        True  # with nobody near, a passer-by still helps (as in the paper's trials)
    )


@dataclass(frozen=True)
class LidarSim:
    fov_deg: float = 270.0
    beams: int = 1081
    rate_hz: float = 20.0
    min_range_m: float = 0.05
    max_range_m: float = 30.0
    noise_m: float = 0.01
    dropout: float = 0.005  # share of beams with no return
    mount: tuple[float, float, float] = (0.20, 0.0, 0.0)  # x, y [m], yaw [rad] in the base frame


@dataclass(frozen=True)
class OdometrySim:
    rate_hz: float = 50.0
    slip_linear: float = 0.02  # relative scale error of the distance travelled (std)
    slip_angular: float = 0.03  # relative scale error of the rotation (std)
    drift_rps: float = 0.002  # gyro-like heading bias (std, drawn once) [rad/s]


@dataclass(frozen=True)
class BarometerSim:
    rate_hz: float = 20.0
    noise_pa: float = 4.0
    p0_pa: float = 101325.0
    weather_rate_std_pa_per_h: float = 16.0  # weather tendency (std); ~200 Pa std drift over a day
    weather_rate_tau_h: float = 3.0  # correlation time of the tendency
    daily_amplitude_pa: float = 120.0  # daily cycle
    door_transient_pa: float = 6.0  # pressure pulse when a nearby door opens or closes
    door_transient_s: float = 1.0  # its decay time constant
    temperature_c: float = 21.0
    mount_height_m: float = 0.5


@dataclass(frozen=True)
class CameraSim:
    enabled: bool = True
    rate_hz: float = 10.0
    width: int = 320
    height: int = 240
    hfov_deg: float = 60.0
    min_depth_m: float = 0.3
    max_depth_m: float = 8.0
    mount_height_m: float = 1.0
    jpeg_quality: int = 80
    mount: tuple[float, float, float] = (0.10, 0.0, 0.0)


@dataclass(frozen=True)
class SimConfig:
    seed: int = 1
    start_time_s: float = 8 * 3600.0  # sim clock starts at 08:00 of day 0 (the daily cycle's phase)
    physics_dt_s: float = 0.02
    robot: RobotSim = field(default_factory=RobotSim)
    people: PeopleSim = field(default_factory=PeopleSim)
    elevators: ElevatorSim = field(default_factory=ElevatorSim)
    helper: HelperSim = field(default_factory=HelperSim)
    lidar: LidarSim = field(default_factory=LidarSim)
    odometry: OdometrySim = field(default_factory=OdometrySim)
    barometer: BarometerSim = field(default_factory=BarometerSim)
    camera: CameraSim = field(default_factory=CameraSim)

    def __post_init__(self) -> None:
        checks = [
            (0.001 <= self.physics_dt_s <= 0.1, "physics_dt_s", "use 0.001 .. 0.1 s"),
            (
                self.robot.width_m > 0 and self.robot.length_m > 0,
                "robot.width_m",
                "give a positive footprint",
            ),
            (
                self.robot.max_linear_mps > 0 and self.robot.max_angular_rps > 0,
                "robot.max_linear_mps",
                "use positive limits",
            ),
            (self.people.per_floor >= 0, "people.per_floor", "use 0 or more"),
            (0 <= self.people.elevator_fraction <= 1, "people.elevator_fraction", "use 0 .. 1"),
            (
                0 < self.people.speed_mps[0] <= self.people.speed_mps[1],
                "people.speed_mps",
                "give [min, max] with 0 < min <= max",
            ),
            (
                self.elevators.speed_mps > 0 and self.elevators.accel_mps2 > 0,
                "elevators.speed_mps",
                "use positive speed and acceleration",
            ),
            (
                0 < self.elevators.door_time_s[0] <= self.elevators.door_time_s[1],
                "elevators.door_time_s",
                "give [min, max] seconds, e.g. [2, 3]",
            ),
            (
                self.elevators.nudge_after_s > self.elevators.dwell_s,
                "elevators.nudge_after_s",
                "use more than dwell_s, typically 20-30 s",
            ),
            (
                self.elevators.nudge_door_time_s >= self.elevators.door_time_s[1],
                "elevators.nudge_door_time_s",
                "use at least door_time_s (nudging closes slowly), e.g. 7",
            ),
            (self.people.stall_s > 0, "people.stall_s", "use a positive number of seconds, e.g. 5"),
            (
                self.lidar.beams >= 2 and 0 < self.lidar.fov_deg <= 360,
                "lidar.beams",
                "use >= 2 beams over 0 < fov <= 360 deg",
            ),
            (
                0 < self.lidar.min_range_m < self.lidar.max_range_m,
                "lidar.max_range_m",
                "need 0 < min_range_m < max_range_m",
            ),
            (0 <= self.lidar.dropout < 1, "lidar.dropout", "use a share in [0, 1)"),
            (
                all(
                    r > 0
                    for r in (
                        self.lidar.rate_hz,
                        self.odometry.rate_hz,
                        self.barometer.rate_hz,
                        self.camera.rate_hz,
                    )
                ),
                "rate_hz",
                "every sensor rate must be > 0",
            ),
            (self.barometer.noise_pa >= 0, "barometer.noise_pa", "use >= 0"),
            (1 <= self.camera.jpeg_quality <= 100, "camera.jpeg_quality", "use 1 .. 100"),
        ]
        for ok, name, fix in checks:
            if not ok:
                raise ConfigError(f"sim config: {name} is invalid ({fix})")


def load_sim_config(path: str | Path | None, overrides: dict | None = None) -> SimConfig:
    """A sim file (None: the defaults) through the one config loader."""
    return load_config(SimConfig, path, overrides, "sim", "give --sim deploy/sim/default.yaml")
