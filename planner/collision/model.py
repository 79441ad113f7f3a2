"""The cell's collision model: the arm's links and the camera body against the table, the
fixture boxes and the part, through FCL (python-fcl, pair by pair: planner/collision/scene.py).

:class:`CollisionSpec` is the cell config's ``collision:`` section as plain values
(drivers/collision_schema.py validates it); :func:`build_model` makes a
:class:`CollisionModel` of it with the arm, hand-eye, camera body, fixture pose and the part
mesh. ``model.clearance(q)`` gives, for joint angles q (rad), the smallest distance (mm,
negative when penetrating) of any link or the camera body to the environment and the pair
that has it, and any contact of the arm with itself (links two joints apart or more).
The shoulder stands on the table: that pair is not checked. ``model.digest`` identifies the
model (every number that shapes it, the part mesh's bytes included): a plan records the
digest it was checked against.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from common.errors import ConfigError
from planner.collision.links import SELF_PAIRS, arm_links, reach_bounds, swept_sphere_mesh
from planner.collision.moving import moving_objects, obstacles_record
from planner.collision.scene import SELF_MIN_MM, ArmObject, Sample, Scene
from planner.kinematics import Arm, body_box_cam

TABLE_SIDE_MM = 4000.0
TABLE_THICKNESS_MM = 100.0


@dataclass(frozen=True)
class FixtureBox:
    """A box obstacle: name, size (x, y, z mm) and its centre pose (4, 4) in the robot base frame."""
    name: str
    size_mm: tuple[float, float, float]
    base_T_box: np.ndarray


@dataclass(frozen=True)
class CableSpec:
    """The camera cable's bend (tool frame, mm): where it leaves, along what, bending toward what
    at its minimum bend radius, and its diameter."""
    exit_mm: tuple[float, float, float]
    direction: tuple[float, float, float]
    bend_toward: tuple[float, float, float]
    bend_radius_mm: float
    diameter_mm: float


@dataclass(frozen=True)
class CollisionSpec:
    """The ``collision:`` section: required clearance, robot model, table top height, boxes."""
    clearance_mm: float = 5.0
    robot_model: str = "ur5e"
    table_z_mm: float | None = 0.0            # None: no table
    fixtures: tuple[FixtureBox, ...] = ()
    file: str = "<cell config>"
    cable: CableSpec | None = None
    obstacles: tuple = ()                     # the cell's moving obstacles (planner/obstacles.py Obstacle)


def spec_from_config(section: dict[str, Any] | None, file: str = "<cell config>",
                     obstacles: Any = None) -> CollisionSpec | None:
    """The validated ``collision:`` section (a plain dict) -> CollisionSpec, or None without one.
    ``obstacles``: the cell config's ``obstacles:`` list (planner/obstacles.py; ConfigError naming
    the field), checked as the volumes they sweep (planner/collision/moving.py)."""
    if section is None:
        return None
    from planner.obstacles import parse_obstacles
    moving = tuple(parse_obstacles(list(obstacles), file=file)) if obstacles else ()
    from planner.geometry import matrix_from_pose6
    boxes = tuple(FixtureBox(str(b["name"]), tuple(map(float, b["size_mm"])),  # type: ignore[arg-type]
                             matrix_from_pose6(b.get("pose", [0, 0, 0, 0, 0, 0])))
                  for b in section.get("fixtures") or ())
    c: dict = section.get("camera_cable") or {}
    v3 = lambda key: (float(c[key][0]), float(c[key][1]), float(c[key][2]))  # noqa: E731
    cable = None if not c else CableSpec(v3("exit_mm"), v3("direction"), v3("bend_toward"),
                                         float(c["bend_radius_mm"]), float(c["diameter_mm"]))
    return CollisionSpec(float(section.get("clearance_mm", 5.0)), str(section.get("robot_model", "ur5e")),
                         section.get("table_z_mm", 0.0), boxes, file, cable, moving)


@dataclass
class Clearance:
    """One configuration's result: the smallest environment distance (mm) and its pair, and the
    arm's contacts with itself (pairs of names)."""
    distance_mm: float
    pair: tuple[str, str]
    self_contacts: tuple[tuple[str, str], ...] = ()

    @property
    def in_contact(self) -> bool:
        return self.distance_mm <= 0 or bool(self.self_contacts)

    def names(self) -> str:
        a, b = self.self_contacts[0] if self.self_contacts else self.pair
        return f"{a} / {b}"


@dataclass
class CollisionModel:
    """The cell's collision geometry (see the module docstring)."""
    arm: Arm
    spec: CollisionSpec
    tcp_T_cam: np.ndarray
    camera_body_mm: tuple[float, ...]
    links: list = field(default_factory=list)
    env: dict = field(default_factory=dict)         # name -> (mesh, base_T_obj)
    digest: str = ""
    moving: list = field(default_factory=list)      # (obstacle name, convex swept piece, base frame)

    def __post_init__(self) -> None:
        self.links = arm_links(self.arm, self.spec.robot_model, self.spec.file)
        box = camera_mesh_tool(self.camera_body_mm, self.tcp_T_cam)
        self.camera_mesh = box
        objects = [ArmObject(ln.name, ln.frame, ln.mesh, np.asarray(ln.centres, float),
                             np.asarray(ln.radius, float)) for ln in self.links]
        # the camera body's bounding points: its corners (radius 0)
        objects.append(ArmObject("camera", 6, box, np.asarray(box.vertices, float), np.zeros(len(box.vertices))))
        self_pairs: tuple[tuple[str, str], ...] = SELF_PAIRS
        if self.spec.cable is not None:
            C, r = cable_centres(self.spec.cable)
            objects.append(ArmObject("cable", 6, swept_sphere_mesh(C, r), C, np.full(len(C), r)))
            self_pairs = SELF_PAIRS + tuple((a, "cable") for a, b in SELF_PAIRS if b == "camera")
        self.scene = Scene(self.arm, objects, {n: v for n, v in self.env.items() if n != "table"},
                           self.spec.table_z_mm, self_pairs, self.moving)
        self.tool_reach_mm = float(max(np.max(np.linalg.norm(o.centres, axis=1) + o.radii) for o in objects
                                       if o.frame == 6))
        self.rho = reach_bounds(self.arm, self.tool_reach_mm)
        self.memo: dict = {}          # planner/collision/motion.py: each linear move checked once
        self.keep_memo = False        # True: check_motion keeps the memo (the arm-aware choice's attempts)

    @property
    def clearance_mm(self) -> float:
        return self.spec.clearance_mm

    def sample(self, q, refine_below: float = -np.inf) -> Sample:
        """Every arm object's distances at joints q (planner/collision/scene.py Scene.sample)."""
        return self.scene.sample(q, refine_below)

    def clearance_of(self, s: Sample) -> Clearance:
        """A sample's smallest environment distance and pair, and the self pairs closer than
        SELF_MIN_MM (1 mm: contact, or so close that the certified step cannot pass them)."""
        selfc = tuple(sorted((min(a, b), max(a, b)) for (a, b), d in zip(self.scene.self_names, s.self_d)
                             if d < SELF_MIN_MM))
        return Clearance(s.best, s.pair, selfc)

    def clearance(self, q) -> Clearance:
        """The smallest distance (mm) of the arm at q (6,) to the environment and its pair
        (link, obstacle), with the arm's contacts with itself."""
        return self.clearance_of(self.sample(q))


CABLE_ARC_POINTS = 7


def cable_centres(c: CableSpec) -> tuple[np.ndarray, float]:
    """The cable bend's envelope: sphere centres (k, 3) on the quarter circle of radius
    ``bend_radius_mm`` leaving ``exit_mm`` along ``direction`` and turning toward ``bend_toward``
    (tool frame), and the cable's radius. Their hull (planner/collision/links.py swept_sphere_mesh)
    holds the bend: beyond it the cable is dressed along the arm (not modelled)."""
    d = np.asarray(c.direction, float) / np.linalg.norm(c.direction)
    t = np.asarray(c.bend_toward, float)
    u = t - np.dot(t, d) * d
    u /= np.linalg.norm(u)
    th = np.linspace(0.0, np.pi / 2, CABLE_ARC_POINTS)
    R = float(c.bend_radius_mm)
    C = np.asarray(c.exit_mm, float) + R * (np.sin(th)[:, None] * d + (1 - np.cos(th))[:, None] * u)
    return C, float(c.diameter_mm) / 2


def camera_mesh_tool(camera_body_mm, tcp_T_cam) -> trimesh.Trimesh:
    """The camera body box (planner/kinematics.py body_box_cam) in the flange frame, cut at the
    flange plane (tool z = 0): what the cell's box puts behind the flange is inside the wrist,
    which the wrist's own envelope covers."""
    lo, hi = body_box_cam(camera_body_mm)
    box = trimesh.creation.box(extents=hi - lo)
    box.apply_translation((lo + hi) / 2)
    box.apply_transform(np.asarray(tcp_T_cam, float))
    V = box.vertices
    if V[:, 2].min() >= 0 or V[:, 2].max() <= 0:
        return box
    pts = [V[V[:, 2] >= 0]]
    for a, b in box.edges_unique:                 # the edges crossing the flange plane
        za, zb = V[a, 2], V[b, 2]
        if za * zb < 0:
            pts.append((V[a] + za / (za - zb) * (V[b] - V[a]))[None])
    hull: trimesh.Trimesh = trimesh.convex.convex_hull(np.concatenate(pts))
    return hull


def _mesh_digest(mesh: trimesh.Trimesh | None) -> str:
    if mesh is None:
        return ""
    h = hashlib.sha256(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    return h.hexdigest()


def build_model(spec: CollisionSpec, arm: Arm, tcp_T_cam, camera_body_mm, base_T_part,
                part_mesh: trimesh.Trimesh | None) -> CollisionModel:
    """The cell's CollisionModel; ConfigError naming the field for a clearance beyond the
    arm's workspace (its reach) and naming the model when its link geometry is missing."""
    reach = abs(arm.a[1]) + abs(arm.a[2]) + arm.d[3] + arm.d[4] + arm.d[5]
    if not 0 <= spec.clearance_mm <= reach:
        raise ConfigError(spec.file, "collision.clearance_mm",
                          f"{spec.clearance_mm:g} mm: must be >= 0 and within the arm's workspace "
                          f"(reach {reach:.0f} mm)")
    env: dict[str, tuple[trimesh.Trimesh, np.ndarray]] = {}
    if spec.table_z_mm is not None:
        T = np.eye(4)
        T[2, 3] = float(spec.table_z_mm) - TABLE_THICKNESS_MM / 2
        env["table"] = (trimesh.creation.box(extents=(TABLE_SIDE_MM, TABLE_SIDE_MM, TABLE_THICKNESS_MM)), T)
    for b in spec.fixtures:
        env[b.name] = (trimesh.creation.box(extents=b.size_mm), np.asarray(b.base_T_box, float))
    if part_mesh is not None:
        env["part"] = (part_mesh, np.asarray(base_T_part, float))
    record = {"spec": {"clearance_mm": spec.clearance_mm, "robot_model": spec.robot_model.lower(),
                       "table_z_mm": spec.table_z_mm,
                       "fixtures": [[b.name, list(b.size_mm), np.round(b.base_T_box, 9).tolist()]
                                    for b in spec.fixtures]},
              **({"cable": [list(spec.cable.exit_mm), list(spec.cable.direction), list(spec.cable.bend_toward),
                            spec.cable.bend_radius_mm, spec.cable.diameter_mm]} if spec.cable is not None else {}),
              "arm": [list(arm.d), list(arm.a), list(arm.alpha), list(arm.q_min), list(arm.q_max)],
              "tcp_T_cam": np.round(np.asarray(tcp_T_cam, float), 9).tolist(),
              "camera_body_mm": list(map(float, camera_body_mm)),
              "base_T_part": np.round(np.asarray(base_T_part, float), 9).tolist(),
              "part_mesh": _mesh_digest(part_mesh),
              **({"obstacles": obstacles_record(spec.obstacles)} if spec.obstacles else {})}
    digest = "sha256:" + hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()[:32]
    return CollisionModel(arm, spec, np.asarray(tcp_T_cam, float), tuple(map(float, camera_body_mm)),
                          env=env, digest=digest, moving=moving_objects(spec.obstacles, base_T_part))
