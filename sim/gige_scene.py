"""The scene of a ``viper run``, handed to the GigE Vision camera emulator of ``viper sim up``.

The in-process sim camera renders the part in the controller's process (sim/sim_cell.py:
wire_run). A GigE Vision camera renders nothing the controller knows: the emulator of
``viper sim up`` (sim/gige_camera.py) must learn what to render. As the UR emulator's control
port tells the true pose (a real controller has no such port), the GigE emulator takes the
scene on a port of its own, ``camera.sim.scene_port`` on 127.0.0.1 (a real camera has none):

- the run (``viper.sim_cell`` entry point :func:`wire_gige`, called by controller/run_setup.py
  for a genicam camera with a ``scene_port``) sends one JSON line, the part supply (the recipe's
  mesh and entities, the seed and the process spread: sim/sim_cell.py:PartSupply) and the
  recipe's camera (:class:`PinholeCamera`); it keeps the same PartSupply, so the run's verdicts
  are judged against the truth of the parts the emulator renders;
- the emulator (:class:`SceneServer`, started by sim/cell_runner.py) builds from it the render
  hook of the in-process run (sim/sim_cell.py:make_render_hook, same seeds), fed by what the
  emulators of the cell know: the UR emulator's true pose (its control port), the EF-232
  emulator's focus counter and f-number, the part id the Modbus PLC presents.

sim imports neither controller nor planner: the camera travels as its numbers.
"""
from __future__ import annotations

import json
import logging
import socket
import threading
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from common.pinhole import pinhole_matrix
from sim.line_client import line_exchange

log = logging.getLogger(__name__)

SCENE_TIMEOUT_S = 10.0
MAX_LINE_BYTES = 64 << 20


@dataclass(frozen=True)
class PinholeCamera:
    """The recipe's camera as the renderer needs it (duck-typed like planner.camera.CameraModel:
    the same pinhole, principal point at the centre)."""
    pixel_pitch_mm: tuple[float, float]
    width_px: int
    height_px: int
    focal_length_mm: float
    f_number: float
    image_distance_mm: float | None = None

    @classmethod
    def of(cls, camera: Any) -> "PinholeCamera":
        rx, ry = (float(v) for v in camera.pixel_pitch_mm)
        return cls((rx, ry), int(camera.width_px), int(camera.height_px),
                   float(camera.focal_length_mm), float(camera.f_number),
                   None if camera.image_distance_mm is None else float(camera.image_distance_mm))

    @property
    def d(self) -> float:
        return self.focal_length_mm if self.image_distance_mm is None else self.image_distance_mm

    def intrinsics(self, image_distance_mm: float | None = None) -> np.ndarray:
        d = self.d if image_distance_mm is None else image_distance_mm
        return pinhole_matrix(d, self.pixel_pitch_mm, self.width_px, self.height_px)

    def to_dict(self) -> dict:
        return {"pixel_pitch_mm": list(self.pixel_pitch_mm), "width_px": self.width_px,
                "height_px": self.height_px, "focal_length_mm": self.focal_length_mm,
                "f_number": self.f_number, "image_distance_mm": self.image_distance_mm}


def scene_payload(*, vertices, faces, entities: dict, camera_model, seed: int, scale_sd: float,
                  entity_sd: dict | None) -> dict:
    """The scene as one JSON document (floats as JSON writes them: repr, exact round trip)."""
    return {"command": "scene", "vertices": np.asarray(vertices, float).tolist(),
            "faces": np.asarray(faces, np.int64).tolist(),
            "entities": {n: [list(map(float, a)), list(map(float, b)), float(nom), float(tol)]
                         for n, (a, b, nom, tol) in entities.items()},
            "camera": PinholeCamera.of(camera_model).to_dict(), "seed": int(seed),
            "scale_sd": float(scale_sd), "entity_sd": None if entity_sd is None else dict(entity_sd)}


def supply_from_payload(p: dict):
    from sim.sim_cell import PartSupply

    ents = {n: (np.asarray(a, float), np.asarray(b, float), nom, tol) for n, (a, b, nom, tol) in p["entities"].items()}
    return PartSupply(np.asarray(p["vertices"], float), np.asarray(p["faces"], np.int64), ents, seed=p["seed"],
                      scale_sd=p["scale_sd"], entity_sd=p["entity_sd"])


def send_scene(host: str, port: int, payload: dict, timeout_s: float = SCENE_TIMEOUT_S) -> str:
    """One scene to the emulator's scene port; its reply (``ok ...``). DeviceConnectionError naming
    the address when nothing takes it, DeviceFault with the emulator's reason when refused."""
    from drivers.errors import DeviceConnectionError, DeviceFault

    data = (json.dumps(payload) + "\n").encode()
    try:
        reply = line_exchange(host, port, data, timeout_s, half_close=True)
    except OSError as exc:
        raise DeviceConnectionError(f"camera.sim.scene_port: no GigE camera emulator takes the scene at "
                                    f"{host}:{port} ({exc.strerror or exc}); start it with `viper sim up --cell "
                                    f"<this cell>`; nothing was moved", device="camera") from None
    text = reply.decode("utf-8", "replace").strip()
    if not text.startswith("ok"):
        raise DeviceFault(f"GigE camera emulator at {host}:{port} refused the scene: {text or 'no reply'}",
                          device="camera", code="scene")
    return text


class SceneServer:
    """The emulator's scene port: one JSON line a connection, ``on_scene(payload)`` then the reply
    ``ok`` (or ``error: <reason>``). Every read is bounded by ``timeout_s``."""

    def __init__(self, on_scene: Callable[[dict], str], *, host: str = "127.0.0.1", port: int = 0,
                 timeout_s: float = SCENE_TIMEOUT_S):
        self.on_scene, self.timeout_s = on_scene, timeout_s
        self._sock = socket.create_server((host, port))
        self._sock.settimeout(0.2)
        self.host, self.port = self._sock.getsockname()[:2]
        self.scenes = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="gige-scene-port", daemon=True)

    def start(self) -> "SceneServer":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self._sock.close()

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return
            with conn:
                self._one(conn)

    def _one(self, conn: socket.socket) -> None:
        conn.settimeout(self.timeout_s)
        buf = b""
        try:
            while not buf.endswith(b"\n") and len(buf) < MAX_LINE_BYTES:
                chunk = conn.recv(1 << 20)
                if not chunk:
                    break
                buf += chunk
            payload = json.loads(buf)
            if not isinstance(payload, dict) or payload.get("command") != "scene":
                raise ValueError("expected {\"command\": \"scene\", ...}")
            reply = "ok " + self.on_scene(payload)
            self.scenes += 1
        except Exception as exc:           # the port must go on serving: the reason goes back
            reply = f"error: {type(exc).__name__}: {exc}"
            log.warning("GigE scene port: %s", reply)
        try:
            conn.sendall((reply + "\n").encode())
        except OSError:
            pass


class EmulatedLens:
    """The EF-232 emulator's lens as the render hook reads it (the driver's ``position()``:
    the focus counter and the f-number the ``pa`` reply states, to 0.1)."""

    def __init__(self, controller):
        self.controller = controller

    def position(self):
        from drivers.protocols import LensPosition

        c = self.controller
        return LensPosition(int(c.focus_counter), int(c.aperture_step), round(c.f_number() * 10) / 10)


class PresentedPart:
    """The Modbus PLC emulator's signal table as the render hook reads it (``read('part_id')``)."""

    def __init__(self, server):
        self.server = server

    def read(self, name: str):
        return self.server.get(name)


def scene_hook(cell_cfg, payload: dict, *, lens, plc, true_pose: Callable[[], np.ndarray]) -> Callable:
    """The render hook of the in-process run (sim/sim_cell.py:wire_run: the same part supply,
    camera, frames, lens error, sensor and rng seeds) for the scene ``payload``."""
    from common.transforms import matrix_from_pose6
    from sim.lens_distortion import LensError
    from sim.render import SensorModel
    from sim.sim_cell import make_render_hook, true_frames

    supply = supply_from_payload(payload)
    cam = dict(payload["camera"])
    rx, ry = (float(v) for v in cam["pixel_pitch_mm"])
    camera = PinholeCamera((rx, ry), int(cam["width_px"]), int(cam["height_px"]),
                           float(cam["focal_length_mm"]), float(cam["f_number"]), cam.get("image_distance_mm"))
    sim = cell_cfg.camera.sim
    tcp_T_cam, base_T_part = true_frames(sim, matrix_from_pose6(np.asarray(cell_cfg.tcp_T_cam, float)),
                                         matrix_from_pose6(np.asarray(cell_cfg.base_T_part, float)))
    return make_render_hook(supply=supply, camera_model=camera, robot=None, lens=lens,
                            calibration=cell_cfg.lens.calibration, plc=plc, tcp_T_cam=tcp_T_cam,
                            base_T_part=base_T_part, rng=np.random.default_rng([int(payload["seed"]), 7]),
                            true_pose=true_pose, lens_error=LensError.from_sim_config(sim),
                            sensor=SensorModel(noise_scale=float(sim.get("noise_scale") or 1.0)))


def wire_gige(cell, cell_cfg, *, vertices, faces, entities, camera_model, calibration, tcp_T_cam, base_T_part,
              seed: int, parts: int, scale_sd: float, entity_sd: dict | None = None):
    """``viper run`` on a genicam camera with ``camera.sim.scene_port`` (entry point
    ``viper.sim_cell``, name ``wire_gige``): hand the scene to the GigE emulator of ``viper sim
    up``; returns the part supply (the truth), the emulator's own. ``cell`` keeps its devices:
    the camera is the genicam driver, the PLC the cell's; ``parts`` is the PLC emulator's to feed."""
    del cell, calibration, tcp_T_cam, base_T_part, parts      # the emulator reads them from its cell
    port = int(cell_cfg.camera.sim["scene_port"])
    payload = scene_payload(vertices=vertices, faces=faces, entities=entities, camera_model=camera_model,
                            seed=seed, scale_sd=scale_sd, entity_sd=entity_sd)
    send_scene("127.0.0.1", port, payload)
    return supply_from_payload(json.loads(json.dumps(payload)))
