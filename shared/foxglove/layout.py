"""The Foxglove layout of the repository (``deploy/foxglove/liftnav.json``), built with
foxglove-sdk's ``foxglove.layouts``: a 3D view following the robot (the current floor's map, the
scan, people, elevator cars and doors, robots, pose, plan; publishing a clicked pose sends it as a
goal to ``liftnav view``), the camera, the mission state and door states over time, and the
mission log. ``python -m shared.foxglove.layout`` rewrites the file; a test keeps it current.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from shared import keys
from shared.foxglove.channels import ROBOTS, SIM_PEOPLE, map_topic, robot_frame, robot_topic

LAYOUT_FILE = Path(__file__).resolve().parents[2] / "deploy" / "foxglove" / "liftnav.json"
# The demo's generated floors are 1..10, the GDC building's 2 and 3: maps of all of them are listed
# (a topic the file does not have is simply absent).
FLOORS = [str(i) for i in range(1, 11)]


def _path(key: str, field: str) -> str:
    """A message path into a json channel named by a liftnav key (quoted: it has no leading /)."""
    return f'"{key}".{field}'


def build(robot: str = "r1"):
    import foxglove.layouts as fl

    mission_log = fl.LogPanel(
        title="mission log", config=fl.LogConfig(topic_to_render=robot_topic(robot, "log"))
    )
    right = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=1.2, content=_camera_panel(robot)),
            fl.SplitItem(proportion=1, content=_state_panel(robot)),
            fl.SplitItem(proportion=1, content=mission_log),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=2, content=_three_d_panel(robot)),
                fl.SplitItem(proportion=1, content=right),
            ],
        )
    )


def _three_d_panel(robot: str):
    """The maps, the scan, people, cars and doors, the robots, the pose and path; goals out."""
    import foxglove.layouts as fl

    three_d_topics = {
        map_topic(f): fl.BaseRendererGridTopicSettings(
            visible=True, color_mode="rgba-fields", frame_locked=True
        )
        for f in FLOORS
    }
    three_d_topics.update(
        {
            robot_topic(robot, "scan"): fl.BaseRendererLaserScanTopicSettings(
                visible=True, point_size=4.0, color_mode="flat", flat_color="#00b050"
            ),
            robot_topic(robot, "people"): fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            robot_topic(robot, "elevators"): fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            ROBOTS: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            SIM_PEOPLE: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            robot_topic(robot, "pose"): fl.BaseRendererPoseTopicSettings(
                visible=True, type="arrow", color="#0b5cd5"
            ),
            robot_topic(robot, "path"): fl.BaseRendererPosesTopicSettings(visible=True),
        }
    )
    return fl.ThreeDeePanel(
        title="map, scan, people, doors",
        config=fl.ThreeDeeConfig(
            follow_tf=robot_frame(robot, "base_link"),
            follow_mode="follow-position",
            topics=three_d_topics,
            publish=fl.ThreeDeePublishSettings(type="pose", pose_topic=robot_topic(robot, "goal")),
        ),
    )


def _camera_panel(robot: str):
    import foxglove.layouts as fl

    return fl.ImagePanel(
        title="camera",
        config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(
                image_topic=robot_topic(robot, "camera/image"),
                calibration_topic=robot_topic(robot, "camera/calibration"),
            )
        ),
    )


def _state_panel(robot: str):
    """Mission phase and outcome, the monitor's door and the barometer's floor over time."""
    import foxglove.layouts as fl

    return fl.StateTransitionsPanel(
        title="mission state",
        config=fl.StateTransitionsConfig(
            paths=[
                fl.StateTransitionsSeries(
                    value=_path(keys.task_status(robot), "phase"), label="phase"
                ),
                fl.StateTransitionsSeries(
                    value=_path(keys.task_status(robot), "outcome"), label="outcome"
                ),
                fl.StateTransitionsSeries(
                    value=_path(keys.elevator_door(robot), "state"), label="door (monitor)"
                ),
                fl.StateTransitionsSeries(
                    value=_path(keys.elevator_floor(robot), "floor_id"), label="floor (barometer)"
                ),
            ]
        ),
    )


def layout_json(robot: str = "r1") -> str:
    return json.dumps(json.loads(build(robot).to_json()), indent=2) + "\n"


def topics(robot: str = "r1") -> set[str]:
    """Every topic the layout shows (message paths' topics included)."""
    found: set[str] = set()

    def walk(obj) -> None:
        if isinstance(obj, dict):
            for k, v in obj.items():
                if k == "topics" and isinstance(v, dict):
                    found.update(v)
                elif isinstance(v, str) and k in (
                    "imageTopic",
                    "calibrationTopic",
                    "topicToRender",
                    "poseTopic",
                ):
                    found.add(v)
                elif k == "value" and isinstance(v, str) and v.startswith('"'):
                    found.add(v.split('"')[1])
                walk(v)
        elif isinstance(obj, list):
            for v in obj:
                walk(v)

    walk(json.loads(layout_json(robot)))
    return found


if __name__ == "__main__":
    LAYOUT_FILE.parent.mkdir(parents=True, exist_ok=True)
    LAYOUT_FILE.write_text(layout_json())
    print(f"wrote {LAYOUT_FILE}", file=sys.stderr)
