"""Writes the Foxglove layout for simrig's MCAP recordings (docs/foxglove/simrig-layout.json)
with Foxglove's own layout model (PyPI foxglove-sdk, `foxglove.layouts`): the cell in 3D
from /tf, the cell camera's image with its calibration, the joint positions and the gripper
over time, and the trial's score.

    python scripts/foxglove-layout.py [URDF] > docs/foxglove/simrig-layout.json

The joints plotted are the URDF's movable joints in the order simrig records them in
/joint_states (its document order); the default URDF is the bundled arm.
"""

import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import foxglove.layouts as fl

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_URDF = ROOT / "sim/robots/simrig_arm/simrig_arm.urdf"


def movable_joints(urdf: Path) -> list[str]:
    robot = ET.parse(urdf).getroot()
    return [
        j.get("name")
        for j in robot.iter("joint")
        if j.get("type") in ("revolute", "continuous", "prismatic")
    ]


def layout(joints: list[str]) -> fl.Layout:
    cell = fl.ThreeDeePanel(
        title="cell (/tf)",
        config=fl.ThreeDeeConfig(follow_tf="world"),
    )
    camera = fl.ImagePanel(
        title="cell camera",
        config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(
                image_topic="/camera/image",
                calibration_topic="/camera/calibration",
            )
        ),
    )
    positions = fl.PlotPanel(
        title="joint positions (/joint_states)",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f"/joint_states.position[{i}]", label=name)
                for i, name in enumerate(joints)
            ],
            show_legend=True,
        ),
    )
    score = fl.RawMessagesPanel(
        title="trial score (/score)",
        config=fl.RawMessagesConfig(topic_path="/score", expansion="all"),
    )
    right = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(proportion=3, content=camera),
            fl.SplitItem(proportion=3, content=positions),
            fl.SplitItem(proportion=2, content=score),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=3, content=cell),
                fl.SplitItem(proportion=2, content=right),
            ],
        )
    )


def main() -> None:
    urdf = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_URDF
    # Indented for review; the content is the SDK's serialisation.
    made = json.loads(layout(movable_joints(urdf)).to_json())
    sys.stdout.write(json.dumps(made, indent=2) + "\n")


if __name__ == "__main__":
    main()
