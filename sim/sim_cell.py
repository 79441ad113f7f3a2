"""The in-process simulated cell that ``viper run`` uses by default.

- :class:`PartSupply`: the simulated parts. Each part id gets a true shape, drawn from a
  generator seeded by (seed, part id), so a run is reproducible and the truth of every
  verdict can be checked afterwards: independent per-entity length deviations
  N(0, entity_sd[name]^2) (the recipe's process spread, ``requirements.process_sd_mm`` /
  ``process_relative_sd``), realised by the smallest displacement of the mesh vertices that
  gives every entity its deviation (first order; the true lengths are then measured on the
  displaced mesh, exactly), and an optional common scale ``1 + N(0, scale_sd)`` about the
  centroid.
- :func:`make_render_hook`: the rendering camera's callable for ``sim.sim_camera``. It
  renders the part the PLC presents, from the pose the simulated arm *actually* holds
  (commanded pose + positioning error, ``SimRobot.true_pose()``), with the lens's
  actual focus distance and f-number.

Only the sim and drivers packages are imported; the camera model and the mesh are
passed in by the caller.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from common.transforms import invert
from sim.render import Scene, SensorModel, render

log = logging.getLogger("viper.sim")


@dataclass
class PartSupply:
    """True sizes of the simulated parts, a function of the part id."""

    vertices: np.ndarray
    faces: np.ndarray
    entities: dict                 # name -> (A, B, nominal_mm, tolerance_mm)
    seed: int = 0
    scale_sd: float = 0.0015
    entity_sd: dict | None = None          # name -> sd (mm) of the independent length deviation
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, float)
        self.faces = np.asarray(self.faces, np.int64)
        self.centroid = self.vertices.mean(axis=0)
        if not (np.isfinite(self.scale_sd) and self.scale_sd >= 0):
            raise ValueError(f"scale_sd: must be >= 0, got {self.scale_sd!r}")
        self._names = list(self.entities)
        sd = self.entity_sd or {}
        bad = {n: v for n, v in sd.items() if n not in self.entities or not (np.isfinite(v) and v >= 0)}
        if bad:
            raise ValueError(f"entity_sd: unknown entity or sd < 0: {bad}")
        self._sd = np.array([float(sd.get(n, 0.0)) for n in self._names])
        self._basis = None
        if np.any(self._sd > 0):
            self._basis = self._deviation_basis()

    def _deviation_basis(self) -> np.ndarray:
        """(3V, k): vertex displacement per unit length change of each entity, the minimum-norm
        solution of J dv = e_j, J the (k, 3V) first-order length map (endpoints are vertices)."""
        V = self.vertices
        J = np.zeros((len(self._names), V.size))
        self._idx = {}
        for j, n in enumerate(self._names):
            a, b = (np.asarray(p, float) for p in self.entities[n][:2])
            ia, ib = (int(np.argmin(np.linalg.norm(V - p, axis=1))) for p in (a, b))
            if np.linalg.norm(V[ia] - a) > 1e-6 or np.linalg.norm(V[ib] - b) > 1e-6:
                raise ValueError(f"entity_sd: {n}: the endpoints are not mesh vertices (cannot deform it alone)")
            self._idx[n] = (ia, ib)
            u = (b - a) / np.linalg.norm(b - a)
            J[j, 3 * ib:3 * ib + 3] += u
            J[j, 3 * ia:3 * ia + 3] -= u
        return np.linalg.pinv(J)

    def scale(self, part_id: int) -> float:
        rng = np.random.default_rng([int(self.seed), int(part_id)])
        return float(1.0 + self.scale_sd * rng.standard_normal())

    def deviations(self, part_id: int) -> np.ndarray:
        """(k,) the drawn per-entity deviations (mm, first order) of part ``part_id``."""
        rng = np.random.default_rng([int(self.seed), int(part_id), 1])
        return self._sd * rng.standard_normal(len(self._sd))

    def true_vertices(self, part_id: int) -> np.ndarray:
        s = self.scale(part_id)
        V = self.vertices
        if self._basis is not None:
            V = V + (self._basis @ self.deviations(part_id)).reshape(V.shape)
        return self.centroid + s * (V - self.centroid)

    def _true_endpoints(self, part_id: int) -> dict:
        s = self.scale(part_id)
        if self._basis is None:
            return {n: tuple(self.centroid + s * (np.asarray(p, float) - self.centroid) for p in (a, b))
                    for n, (a, b, _, _) in self.entities.items()}
        V = self.true_vertices(part_id)
        return {n: (V[ia], V[ib]) for n, (ia, ib) in self._idx.items()}

    def true_lengths(self, part_id: int) -> dict[str, float]:
        return {n: float(np.linalg.norm(b - a)) for n, (a, b) in self._true_endpoints(part_id).items()}

    def conforms(self, part_id: int) -> dict[str, bool]:
        L = self.true_lengths(part_id)
        return {n: abs(L[n] - nom) <= tol for n, (_, _, nom, tol) in self.entities.items()}

    def scene(self, part_id: int) -> Scene:
        if part_id not in self._cache:
            v = self.true_vertices(part_id)
            ents = self._true_endpoints(part_id)
            if len(self._cache) > 8:
                self._cache.clear()
            self._cache[part_id] = Scene(v, self.faces, entities=ents)
        return self._cache[part_id]


def emulator_true_pose(host: str, port: int = 29990, timeout_s: float = 2.0):
    """A callable returning the UR emulator's true base_T_tcp (mm): its control port's
    ``status`` (ground truth; a real controller has no such thing)."""
    import json

    from sim.ur_emulator_process import control_request
    from sim.ur_kinematics import matrix_from_pose_vector

    def true_pose() -> np.ndarray:
        T = matrix_from_pose_vector(json.loads(control_request(host, port, "status", timeout_s))["true_pose"])
        T[:3, 3] *= 1000.0
        return T

    return true_pose


def make_render_hook(*, supply: PartSupply, camera_model, robot, lens, calibration, plc,
                     tcp_T_cam: np.ndarray, base_T_part: np.ndarray, rng: np.random.Generator,
                     supersample: int | None = None, true_pose=None, lens_error=None, sensor=None,
                     fiducials=None):
    """The ``render(exposure_us=, gain_db=, frame_id=)`` callable for SimCamera.

    ``true_pose``: callable giving the arm's true base_T_tcp (default: ``robot.true_pose``);
    ``lens_error``: a sim.lens_distortion.LensError (principal offset, distortion) the frames get;
    ``sensor``: the rendering sensor (sim.render.SensorModel; default its defaults);
    ``fiducials``: the fixture's ArUco markers (the cell's ``fiducials``, fixed in the part frame),
    drawn in every frame at the true pose."""
    true_pose = true_pose or robot.true_pose
    render_camera = camera_model if lens_error is None else lens_error.camera(camera_model)
    tcp_T_cam = np.asarray(tcp_T_cam, float)
    base_T_part = np.asarray(base_T_part, float)

    def hook(exposure_us: float, gain_db: float, frame_id: int):
        part_id = int(plc.read("part_id"))
        base_T_tcp = true_pose()
        base_T_cam = base_T_tcp @ tcp_T_cam
        cam_T_part = invert(base_T_cam) @ base_T_part
        pos = lens.position()
        focus_mm = float(calibration.distance_from_counts(pos.focus_counts))
        res = render(supply.scene(part_id), render_camera, cam_T_part, focus_distance_mm=focus_mm,
                     f_number=float(pos.f_number), exposure_us=exposure_us, gain_db=gain_db, rng=rng,
                     supersample=supersample, sensor=sensor, fiducials=fiducials)
        image = res.image if lens_error is None else lens_error.apply(res.image, np.asarray(res.truth["K"]))
        meta = {"truth": getattr(res, "truth", None), "part_id": part_id, "true_cam_T_part": cam_T_part.tolist(),
                "true_scale": supply.scale(part_id)}
        return image, meta

    return hook


def wire_run(cell, cell_cfg, *, vertices, faces, entities, camera_model, calibration, tcp_T_cam, base_T_part,
             seed: int, parts: int, scale_sd: float, entity_sd: dict | None = None, fiducials=None,
             start_joints=None) -> PartSupply:
    """``viper run`` on a cell whose camera is ``sim`` (entry point ``viper.sim_cell``): parts of
    known true size, a feeder that presents exactly ``parts`` parts on the in-process PLC, and
    the rendering camera in place of ``cell.camera``. Returns the part supply (the truth).

    ``plc.sim.feeder.same_part: true`` (a type-1 study in production, VDA 5 / AIAG MSA): the
    feeder presents the one master part ``first_part_id`` ``parts`` times (same true size,
    same id), so the report's type-1 figures and drift flag see the measurement alone.
    ``camera.sim.noise_scale``: the rendering sensor's noise sd times this (default 1).
    ``fiducials``: the cell's fixture markers (controller/measure/fiducial_pose.py Fiducials), drawn
    in every frame (sim/fiducial_render.py).
    The in-process arm (robot backend ``sim``) of a cell with a ``collision:`` section checks its
    moves against the cell's collision model with this part (sim/sim_robot_check.py), starting in
    ``start_joints`` (rad: the plan's checked home joints; None: the home pose's best free branch)."""
    from sim.lens_distortion import LensError
    from sim.sim_camera import SimCamera
    from sim.sim_plc import PartFeeder

    supply = PartSupply(vertices, faces, entities, seed=seed, scale_sd=scale_sd, entity_sd=entity_sd)
    if hasattr(cell.robot, "use_motion_check"):     # the in-process arm checks its own moves
        from sim.sim_robot_check import install

        log.info("robot %s", install(cell.robot, cell_cfg, vertices, faces, start_joints))
    if cell_cfg.plc.backend == "sim":     # the in-process PLC presents exactly `parts` parts
        feeder_cfg = dict(cell_cfg.plc.sim.get("feeder") or {})
        first = int(feeder_cfg.get("first_part_id", 1001))
        ids = [first] * parts if feeder_cfg.get("same_part") else list(range(first, first + parts))
        feeder = PartFeeder(ids,
                            result_timeout_s=float(feeder_cfg.get("result_timeout_s", 60.0)),
                            ack_timeout_s=float(feeder_cfg.get("ack_timeout_s", 5.0)),
                            interval_s=float(feeder_cfg.get("interval_s", 0.0)))
        feeder.disconnect_hook = lambda: cell.plc.inject("disconnect")
        cell.plc.feeder = feeder
    tcp_T_cam, base_T_part = true_frames(cell_cfg.camera.sim, tcp_T_cam, base_T_part)
    hook = make_render_hook(supply=supply, camera_model=camera_model, robot=cell.robot, lens=cell.lens,
                            calibration=calibration, plc=cell.plc, tcp_T_cam=tcp_T_cam, base_T_part=base_T_part,
                            rng=np.random.default_rng([seed, 7]), true_pose=_true_pose_source(cell, cell_cfg),
                            lens_error=LensError.from_sim_config(cell_cfg.camera.sim),
                            sensor=SensorModel(noise_scale=float(cell_cfg.camera.sim.get("noise_scale") or 1.0)),
                            fiducials=fiducials)
    cam = cell.camera
    cell.camera = SimCamera(camera_model.width_px, camera_model.height_px, render=hook,
                            exposure_us=cam.exposure_us, gain_db=cam.gain_db, name=cam.name,
                            checks=cam.checks)
    return supply


def true_frames(sim: dict, tcp_T_cam: np.ndarray, base_T_part: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The simulated cell's true hand-eye and fixture: ``camera.sim.true_tcp_T_cam`` /
    ``true_base_T_part`` (pose6) when given, else the config's ``tcp_T_cam`` / ``base_T_part`` (exact)."""
    from common.transforms import matrix_from_pose6

    he, fx = sim.get("true_tcp_T_cam"), sim.get("true_base_T_part")
    X = np.asarray(tcp_T_cam, float) if he is None else matrix_from_pose6(he)
    Y = np.asarray(base_T_part, float) if fx is None else matrix_from_pose6(fx)
    return X, Y


def _true_pose_source(cell, cell_cfg):
    """Where the renderer learns the arm's true pose: the in-process arm's true_pose(), or
    the UR emulator's control port (``viper sim up``); a real arm cannot tell it."""
    if hasattr(cell.robot, "true_pose"):
        return cell.robot.true_pose
    if cell_cfg.robot.backend == "ur_rtde":
        return emulator_true_pose(cell_cfg.robot.host)
    raise ValueError(f"camera.backend: a sim camera needs a simulated arm to know the true pose "
                     f"(robot backend is {cell_cfg.robot.backend!r})")
