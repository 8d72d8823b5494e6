"""The 3D scene in viser: the operator's skeleton, the robot posed by the commands sent, raw vs filtered plots.

World frame: the sensor's (y up, x to the operator's right as they face the sensor, z away from it), with the
operator's shoulders at the origin; the robot stands beside them in its body frame (docs/kinematics.md), which
matches the operator's when they face the sensor. The camera looks from the sensor's side, so both face it.
Colours tell each arm's state: tracking green, holding amber, resting blue, idle grey.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.errors import ExtraMissingError
from telearm.kinematics import RobotModel, load_robot_model
from telearm.pipeline import HOLDING, IDLE, RESTING, TRACKING
from telearm.skeleton import usable
from telearm.view.frame import ViewFrame, ViewLayout, canonical_index
from telearm.view.robot_pose import REFERENCE_POINTS, ROBOT_OFFSET, arm_points, arm_state, marker_radii

FloatArray = NDArray[np.float64]

VIEW_HINT = "the live view needs the 'view' extra: pip install 'telearm[view]'"
STATE_COLOURS: dict[str, tuple[int, int, int]] = {
    TRACKING: (40, 170, 80),
    HOLDING: (235, 150, 20),
    RESTING: (60, 110, 220),
    IDLE: (140, 140, 140),
}
BODY_COLOUR = (200, 200, 205)
#: Seconds of history in the scrolling plots.
PLOT_WINDOW_S = 10.0


def import_viser() -> Any:
    """viser, or a one-line hint when the extra is missing."""
    try:
        import viser
    except ImportError as e:
        raise ExtraMissingError(f"{VIEW_HINT} ({e})") from None
    return viser


def make_server(port: int = 0) -> Any:
    """A viser server on loopback only (port 0: a free one)."""
    viser = import_viser()
    if port == 0:
        import socket

        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    server.scene.set_up_direction("+y")
    server.scene.configure_default_lights(cast_shadow=False)  # shadows cost a software renderer dearly
    server.initial_camera.position = (-0.45, 0.25, -2.6)
    server.initial_camera.look_at = (-0.45, -0.2, 0.0)
    server.gui.configure_theme(control_width="medium", show_share_button=False)
    server.gui.main_panel.dock_right()  # plots beside the 3D view, not over it
    return server


def _quat_from_matrix(R: FloatArray) -> FloatArray:
    """A rotation matrix as a unit quaternion (w, x, y, z)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def _along(direction: FloatArray, axis: FloatArray) -> FloatArray:
    """The quaternion (w, x, y, z) turning the local ``axis`` onto ``direction`` (unit vectors)."""
    c = float(np.dot(axis, direction))
    v = np.cross(axis, direction)
    if c < -1.0 + 1e-9:  # opposite: half a turn about any axis normal to ``axis``
        n = np.cross(axis, [1.0, 0.0, 0.0])
        if np.linalg.norm(n) < 1e-6:
            n = np.cross(axis, [0.0, 1.0, 0.0])
        n = n / np.linalg.norm(n)
        return np.array([0.0, *n])
    q = np.array([1.0 + c, *v])
    return np.asarray(q / np.linalg.norm(q), dtype=np.float64)


#: The axis viser draws a cylinder along (three.js's CylinderGeometry turned onto z by viser).
CYLINDER_AXIS = np.array([0.0, 0.0, 1.0])


def _along_z(directions: FloatArray) -> FloatArray:
    """Quaternions (w, x, y, z), (N, 4), turning the z axis onto each unit direction (N, 3)."""
    c = directions[:, 2]
    q = np.stack([1.0 + c, -directions[:, 1], directions[:, 0], np.zeros_like(c)], axis=1)  # 1 + z.d, z x d
    opposite = c < -1.0 + 1e-9
    q[opposite] = (0.0, 1.0, 0.0, 0.0)  # half a turn about x
    return np.asarray(q / np.linalg.norm(q, axis=1, keepdims=True), dtype=np.float64)


def _unit_cylinder(radius: float, sections: int = 12) -> tuple[FloatArray, NDArray[np.uint32]]:
    """Vertices and faces of a cylinder of height 1 along z, centred on the origin."""
    import trimesh  # viser's own dependency

    mesh = trimesh.creation.cylinder(radius=radius, height=1.0, sections=sections)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.uint32)


class OperatorDrawing:
    """A skeleton as cylinders, one per bone, in one batched mesh (one update a frame however many bones),
    its arms coloured by the robot's arm states."""

    def __init__(self, server: Any, layout: ViewLayout, name: str = "/operator", offset: FloatArray | None = None):
        self.server = server
        self.layout = layout
        self.bones = layout.bones()
        self.offset = np.zeros(3) if offset is None else np.asarray(offset, dtype=np.float64)
        idx = canonical_index(layout)
        self._shoulders = [idx[j] for j in ("ShoulderLeft", "ShoulderRight") if j in idx]
        self._a = np.array([a for a, _, _ in self.bones], dtype=np.intp)
        self._b = np.array([b for _, b, _ in self.bones], dtype=np.intp)
        self._sides = [side for _, _, side in self.bones]
        n = max(len(self.bones), 1)
        vertices, faces = _unit_cylinder(0.018)
        self.handle = server.scene.add_batched_meshes_simple(
            f"{name}/bones", vertices, faces, batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
            batched_positions=np.zeros((n, 3)), batched_scales=np.zeros((n, 3)),
            batched_colors=np.tile(BODY_COLOUR, (n, 1)).astype(np.uint8), lod="off",
        )  # fmt: skip

    def show(self, frame: ViewFrame, arm_states: dict[str, str]) -> None:
        if not self.bones:
            return
        pos = frame.positions
        ok = usable(pos, frame.confidence)
        if not self._shoulders or not all(ok[i] for i in self._shoulders):
            return  # keep the last drawing: an untracked frame has nothing new to show
        centre = np.mean(pos[self._shoulders], axis=0) - self.offset
        pa, pb = pos[self._a] - centre, pos[self._b] - centre
        d = pb - pa
        length = np.linalg.norm(d, axis=1)
        drawn = ok[self._a] & ok[self._b] & (length > 1e-6)
        unit = np.where(drawn[:, None], d / np.where(length > 1e-6, length, 1.0)[:, None], [0.0, 0.0, 1.0])
        scales = np.where(drawn[:, None], np.stack([np.ones_like(length), np.ones_like(length), length], 1), 0.0)
        colours = np.array(
            [STATE_COLOURS[arm_states.get(side, IDLE)] if side else BODY_COLOUR for side in self._sides], np.uint8
        )
        with self.server.atomic():
            self.handle.batched_positions = np.where(drawn[:, None], (pa + pb) / 2.0, 0.0)
            self.handle.batched_wxyzs = _along_z(unit)
            self.handle.batched_scales = scales
            self.handle.batched_colors = colours


class RobotDrawing:
    """The robot posed by forward kinematics of the commands sent: Telebot as boxes and cylinders, a URDF
    robot (Poppy) with its meshes; coloured markers at the shoulders, joints, elbows and wrists."""

    def __init__(self, server: Any, model: RobotModel, offset: FloatArray = ROBOT_OFFSET) -> None:
        self.server = server
        self.model = model
        self.offset = np.asarray(offset, dtype=np.float64)
        self.urdf_view: Any = None
        self._urdf_names: tuple[str, ...] = ()
        robot = model.robot
        self.markers: dict[str, Any] = {}
        for name, r in marker_radii(model).items():
            self.markers[name] = server.scene.add_icosphere(name, radius=r, color=STATE_COLOURS[IDLE])
        self.limbs: dict[str, Any] = {}
        if robot is not None and "urdf" in robot.extra:
            self._add_urdf(robot.extra["urdf"], Path(robot.source).parent if robot.source else Path.cwd())
        else:
            self._add_primitives()

    def _add_primitives(self) -> None:
        scene = self.server.scene
        arms = self.model.arms
        width = float(np.linalg.norm(arms["right"].shoulder - arms["left"].shoulder)) if len(arms) == 2 else 0.4
        scene.add_box(
            "/robot/torso", color=BODY_COLOUR, dimensions=(width * 0.9, 0.5, 0.16),
            position=self.offset + np.array([0.0, -0.27, 0.0]),
        )  # fmt: skip
        scene.add_icosphere("/robot/head", radius=0.1, color=BODY_COLOUR, position=self.offset + [0.0, 0.17, 0.0])
        for side, arm in arms.items():
            for seg, length in (("upper", arm.upper_length), ("fore", arm.fore_length)):
                self.limbs[f"{side}.{seg}"] = scene.add_cylinder(
                    f"/robot/{side}/{seg}", radius=0.035, height=length, color=STATE_COLOURS[IDLE]
                )

    def _add_urdf(self, section: Any, base: Path) -> None:
        try:
            import yourdfpy
            from viser.extras import ViserUrdf
        except ImportError as e:
            raise ExtraMissingError(f"{VIEW_HINT} ({e})") from None
        from telearm.kinematics.urdf import urdf_arms

        assert self.model.robot is not None
        arms = urdf_arms(section, self.model.robot.extra["arm"], self.model.robot.source, base)
        urdf_file = base / section["file"]

        def mesh_path(fname: str) -> str:  # "package://meshes/x.STL": the package is the URDF's folder
            return str(urdf_file.parent / fname.removeprefix("package://"))

        urdf = yourdfpy.URDF.load(
            str(urdf_file), build_scene_graph=True, load_meshes=True, filename_handler=mesh_path
        )
        root = self.server.scene.add_frame(
            "/robot/urdf", show_axes=False, wxyz=_quat_from_matrix(arms.B),
            position=self.offset - arms.B @ arms.origin,
        )  # fmt: skip
        del root
        self.urdf_view = ViserUrdf(self.server, urdf, root_node_name="/robot/urdf")
        self._urdf_names = tuple(self.urdf_view.get_actuated_joint_names())
        self._native = {
            native: (side, j) for side, arm in self.model.arms.items() for j, native in enumerate(arm.native_names)
        }

    def show(self, servo_deg: FloatArray, states: tuple[str, ...]) -> dict[str, str]:
        """Pose and colour the robot; returns each arm's state."""
        from telearm.view.robot_pose import arm_joints

        per_arm = arm_state(self.model, states)
        points = arm_points(self.model, servo_deg, self.offset)
        with self.server.atomic():
            for side, p in points.items():
                colour = STATE_COLOURS[per_arm[side]]
                arm = self.model.arms[side]
                self.markers[f"/robot/{side}/shoulder"].position = p.shoulder
                self.markers[f"/robot/{side}/elbow"].position = p.elbow
                self.markers[f"/robot/{side}/wrist"].position = p.wrist
                for n, xyz in zip(arm.joint_names, p.joints, strict=True):
                    self.markers[f"/robot/{side}/joint/{n.split('.', 1)[1]}"].position = xyz
                for name in (f"/robot/{side}/elbow", f"/robot/{side}/wrist"):
                    self.markers[name].color = colour
                for seg, a, b in (("upper", p.shoulder, p.elbow), ("fore", p.elbow, p.wrist)):
                    limb = self.limbs.get(f"{side}.{seg}")
                    if limb is None:
                        continue
                    d = b - a
                    limb.position = (a + b) / 2.0
                    limb.wxyz = _along(d / max(float(np.linalg.norm(d)), 1e-9), CYLINDER_AXIS)
                    limb.color = colour
            if self.urdf_view is not None:
                q = arm_joints(self.model, servo_deg)
                cfg = np.zeros(len(self._urdf_names))
                for k, native in enumerate(self._urdf_names):
                    where = self._native.get(native)
                    if where is not None:
                        cfg[k] = q[where[0]][where[1]]
                self.urdf_view.update_cfg(cfg)
        return per_arm


@dataclass
class _History:
    t: deque[float]
    raw: deque[FloatArray]
    filtered: deque[FloatArray]


class Plots:
    """Scrolling raw vs filtered angle plots, one per channel (the channel its servo follows)."""

    def __init__(self, server: Any, layout: ViewLayout, max_points: int = 600) -> None:
        self.layout = layout
        self.history = _History(deque(maxlen=max_points), deque(maxlen=max_points), deque(maxlen=max_points))
        self.handles = []
        folder = server.gui.add_folder("raw vs filtered (degrees)")
        with folder:
            for ch in layout.channels:
                empty = (np.zeros(2), np.full(2, np.nan), np.full(2, np.nan))
                self.handles.append(
                    server.gui.add_uplot(
                        empty,
                        ({"label": "t (s)"}, {"label": "raw", "stroke": "#999999", "width": 1},
                         {"label": "filtered", "stroke": "#d03030", "width": 2}),
                        title=ch, aspect=3.0, scales={"x": {"time": False}},
                    )
                )  # fmt: skip

    def _clear(self) -> None:
        self.history.t.clear()
        self.history.raw.clear()
        self.history.filtered.clear()

    def add(self, frame: ViewFrame) -> None:
        h = self.history
        if h.t and frame.t < h.t[-1]:  # a recording started over, or the scrubber went back
            self._clear()
        h.t.append(frame.t)
        h.raw.append(frame.raw)
        h.filtered.append(frame.filtered)

    def set_history(self, t: FloatArray, raw: FloatArray, filtered: FloatArray) -> None:
        h = self.history
        self._clear()
        h.t.extend(t.tolist())
        h.raw.extend(raw)
        h.filtered.extend(filtered)

    def redraw(self) -> None:
        h = self.history
        if len(h.t) < 2:
            return
        t = np.array(h.t)
        keep = t >= t[-1] - PLOT_WINDOW_S
        raw = np.array(h.raw)[keep]
        filt = np.array(h.filtered)[keep]
        tk = t[keep]
        for k, handle in enumerate(self.handles):
            handle.data = (tk, raw[:, k], filt[:, k])


class Scene:
    """Operator, robot and plots on one viser server; ``show`` draws one frame."""

    def __init__(self, server: Any, layout: ViewLayout, model: RobotModel | None = None) -> None:
        self.server = server
        self.layout = layout
        self.model = model if model is not None else load_robot_model(layout.robot_file)
        self.status = server.gui.add_markdown("waiting for the first frame")
        self.robot = RobotDrawing(server, self.model)
        self.operator = OperatorDrawing(server, layout)
        self.plots = Plots(server, layout)
        server.scene.add_grid("/floor", width=4.0, height=4.0, plane="xz", position=(-0.4, -1.0, 0.0))
        for name, (radius, xyz) in REFERENCE_POINTS.items():
            server.scene.add_icosphere(name, radius=radius, color=BODY_COLOUR, position=xyz, subdivisions=1)
        self.shown = 0

    def show(self, frame: ViewFrame, label: str = "") -> None:
        states = self.robot.show(frame.servo, frame.states)
        self.operator.show(frame, states)
        arms = ", ".join(f"{side} **{state}**" for side, state in states.items())
        self.status.content = f"t = {frame.t:.2f} s{label} · {arms}"
        self.shown += 1
