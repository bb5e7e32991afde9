"""Every bus message type (ARCHITECTURE section 3).

Import from here: ``from shared.msgs import LaserScan``."""

from shared.msgs.base import Header, Message, Pose2D, values_equal
from shared.msgs.control import Twist
from shared.msgs.elevator import DoorState, ElevatorCall, ElevatorClaim, FloorState, HallLantern
from shared.msgs.health import DeviceHealth, Health
from shared.msgs.maps import FloorTransform, OccupancyGrid
from shared.msgs.nav import NavGoal, NavGoalReply, NavStatus, Path, PoseEstimate
from shared.msgs.people import CarOccupancy, PeopleTracks, Track
from shared.msgs.sensors import LaserScan, Odometry, Pressure, RGBDFrame
from shared.msgs.sim import (
    Clock,
    Collision,
    DevicePlug,
    ElevatorTruth,
    PeopleTruth,
    PersonTruth,
    RobotTruth,
)
from shared.msgs.task import HelpRequest, TaskCancel, TaskGoal, TaskGoalReply, TaskStatus

ALL_MESSAGE_TYPES: tuple[type[Message], ...] = (
    LaserScan,
    Odometry,
    Pressure,
    RGBDFrame,
    Twist,
    DoorState,
    HallLantern,
    FloorState,
    ElevatorClaim,
    ElevatorCall,
    OccupancyGrid,
    FloorTransform,
    PoseEstimate,
    Path,
    NavGoal,
    NavGoalReply,
    NavStatus,
    PeopleTracks,
    TaskGoal,
    TaskGoalReply,
    TaskCancel,
    TaskStatus,
    HelpRequest,
    Clock,
    RobotTruth,
    PeopleTruth,
    ElevatorTruth,
    Health,
    DevicePlug,
)

__all__ = [
    "ALL_MESSAGE_TYPES",
    "CarOccupancy",
    "Clock",
    "Collision",
    "DeviceHealth",
    "DevicePlug",
    "DoorState",
    "ElevatorCall",
    "ElevatorClaim",
    "ElevatorTruth",
    "FloorState",
    "FloorTransform",
    "HallLantern",
    "Header",
    "Health",
    "HelpRequest",
    "LaserScan",
    "Message",
    "NavGoal",
    "NavGoalReply",
    "NavStatus",
    "OccupancyGrid",
    "Odometry",
    "Path",
    "PeopleTracks",
    "PeopleTruth",
    "PersonTruth",
    "Pose2D",
    "PoseEstimate",
    "Pressure",
    "RGBDFrame",
    "RobotTruth",
    "TaskCancel",
    "TaskGoal",
    "TaskGoalReply",
    "TaskStatus",
    "Track",
    "Twist",
    "values_equal",
]
