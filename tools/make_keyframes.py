"""Make the `rest` and `grasp` keyframes of both scenes by stepping the actuators.

The fingers are never placed into a grasp: each keyframe is the simulated state after a
command sequence on the 5-level actor grid, starting from open fingers with the ball on its
support. Run from the repository root after changing the model, then commit the scenes::

    python tools/make_keyframes.py          # rewrites the <keyframe> blocks in models/scene*.xml
    python tools/make_keyframes.py --check  # only reports what it would write
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import mujoco
import numpy as np

MODELS = Path(__file__).resolve().parents[1] / "models"
ACTORS = [f"finger{f}_{k}" for f in range(1, 5) for k in ("lateral", "swing", "bend")]
SUBSTEPS = 50  # one 0.2 s control period at the 4 ms timestep
OPEN_LEVELS = {"lateral": 2, "swing": 0, "bend": 0}


class Stepper:
    """Steps a scene on the 5-level grid, like the skill env's actions do."""

    def __init__(self, scene: str) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(MODELS / scene))
        self.data = mujoco.MjData(self.model)
        self.act_ids = [self.model.actuator(n).id for n in ACTORS]
        self.qadr = [self.model.jnt_qposadr[self.model.joint(n).id] for n in ACTORS]
        rng = self.model.actuator_ctrlrange[self.act_ids]
        self.grid = np.linspace(rng[:, 0], rng[:, 1], 5, axis=1)  # (12, 5) radians
        self.levels = np.array([OPEN_LEVELS[n.split("_")[1]] for n in ACTORS])
        self.ball_qadr = self.model.jnt_qposadr[self.model.joint("ball_free").id]

    def targets(self) -> np.ndarray:
        return self.grid[np.arange(12), self.levels]

    def place(self, ball_pos: np.ndarray) -> None:
        """Reset: open fingers at rest (qpos = act = ctrl = targets), ball at ``ball_pos``."""
        mujoco.mj_resetData(self.model, self.data)
        t = self.targets()
        for i, a in enumerate(self.act_ids):
            self.data.qpos[self.qadr[i]] = t[i]
            self.data.ctrl[a] = t[i]
            self.data.act[self.model.actuator_actadr[a]] = t[i]
        self.data.qpos[self.ball_qadr : self.ball_qadr + 3] = ball_pos
        self.data.qpos[self.ball_qadr + 3 : self.ball_qadr + 7] = [1, 0, 0, 0]
        mujoco.mj_forward(self.model, self.data)

    def move(self, kind: str, delta: int, periods: int = 1) -> None:
        """All four fingers move actor ``kind`` by ``delta`` levels, then ``periods`` wait."""
        for i, n in enumerate(ACTORS):
            if n.endswith(kind):
                self.levels[i] = np.clip(self.levels[i] + delta, 0, 4)
        self.hold(periods)

    def hold(self, periods: int) -> None:
        self.data.ctrl[self.act_ids] = self.targets()
        for _ in range(periods * SUBSTEPS):
            mujoco.mj_step(self.model, self.data)

    def keyframe(self, name: str) -> str:
        d = self.data
        fmt = lambda a: " ".join(f"{v:.6g}" for v in np.asarray(a).ravel())  # noqa: E731
        mocap = f'\n         mpos="{fmt(d.mocap_pos)}"' if self.model.nmocap else ""
        return (
            f'    <key name="{name}"\n         qpos="{fmt(d.qpos)}"\n'
            f'         qvel="{fmt(d.qvel)}"\n         act="{fmt(d.act)}"\n'
            f'         ctrl="{fmt(d.ctrl)}"{mocap}/>'
        )


def upright() -> list[str]:
    s = Stepper("scene.xml")
    s.place(np.array([0.0, 0.0, 0.1155]))  # ball dropped 0.2 mm onto the seat
    s.hold(10)
    rest = s.keyframe("rest")
    for _ in range(4):
        s.move("bend", +1)  # bend first: tips go under the ball's equator
    for _ in range(3):
        s.move("swing", +1)  # then forward: the tips wedge under the ball and lift it
    s.move("bend", -1, periods=10)  # the lift gait's last move: levels 2/3/3, room both ways
    s.hold(15)
    return [rest, s.keyframe("grasp")]


def top_mounted() -> list[str]:
    s = Stepper("scene_top_mounted.xml")
    ball_z = 0.30 - 0.08  # ball centre 80 mm below the socket, resting on the support pads
    pads_z = ball_z - 0.04233  # pads of 6 mm radius at 18 mm from the axis touch the ball
    s.data.mocap_pos[0] = [0.0, 0.0, pads_z]
    s.place(np.array([0.0, 0.0, ball_z]))
    s.data.mocap_pos[0] = [0.0, 0.0, pads_z]
    s.hold(10)
    rest = s.keyframe("rest")
    for _ in range(4):
        s.move("bend", +1)
    for _ in range(2):  # hanging, the tips must stay beyond the equator: only two steps forward
        s.move("swing", +1)
    for _ in range(40):  # the experimenter lowers the support plate away, 2 mm per period
        s.data.mocap_pos[0, 2] -= 0.002
        s.hold(1)
    s.hold(25)
    return [rest, s.keyframe("grasp")]


def write(scene: str, keys: list[str], check: bool) -> None:
    path = MODELS / scene
    text = path.read_text()
    block = "  <keyframe>\n" + "\n".join(keys) + "\n  </keyframe>\n"
    if "<keyframe>" in text:
        text = re.sub(r"  <keyframe>.*?</keyframe>\n", lambda _: block, text, flags=re.S)
    else:
        text = text.replace("</mujoco>", block + "</mujoco>")
    if check:
        print(f"--- {scene}\n{block}")
    else:
        path.write_text(text)
        print(f"wrote keyframes of {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="print instead of writing")
    args = parser.parse_args()
    write("scene.xml", upright(), args.check)
    write("scene_top_mounted.xml", top_mounted(), args.check)


if __name__ == "__main__":
    main()
