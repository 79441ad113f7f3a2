"""The engine's device steps (controller.sequencer.engine.RunEngine's handlers of the
plan messages that touch a device: move, set_lens, capture, measure, decide, read,
read_many, write) and the recovery work it does on Reset/Clear (connect, clear the robot,
initialise the lens, locate the arm). Each turns a device's failure into a StepFault with
the result code the fault table gives (controller/sequencer/result_codes.py)."""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from common.transforms import pose_distance
from controller import decision
from controller.sequencer.messages import StepFault
from controller.sequencer.result_codes import ResultCode
from drivers.errors import DeviceConnectionError, DeviceError, DeviceTimeout

RC = ResultCode

BAD_FRAME_CODES = frozenset({"black", "saturated", "format"})
"""DeviceFault codes a camera backend uses when its own frame checks refuse a frame."""


def check_frame(frame, black_level: float, min_std: float) -> None:
    """Refuse an unusable frame (raises ValueError with the reason). Looks at a
    1-in-4 subsample in each direction: cheap and enough to see black/flat."""
    img = getattr(frame, "image", None)
    if img is None:
        raise ValueError("frame has no image")
    img = np.asarray(img)
    if img.ndim not in (2, 3) or img.shape[0] < 2 or img.shape[1] < 2:
        raise ValueError(f"frame image has shape {img.shape}")
    sub = img[::4, ::4].astype(np.float32, copy=False)
    if not np.all(np.isfinite(sub)):
        raise ValueError("frame has non-finite pixels")
    mx = float(sub.max())
    if mx <= black_level:
        raise ValueError(f"black frame (max {mx:g} <= black level {black_level:g})")
    sd = float(sub.std())
    if sd < min_std:
        raise ValueError(f"flat frame (pixel sd {sd:.3g} < {min_std:g})")


def exposure_at_f_number(exposure_us: float, ref_f_number: float, f_number: float) -> float:
    """The exposure (us) giving at f-number ``f_number`` the image level ``exposure_us`` gives at
    ``ref_f_number``: image irradiance goes as 1/N^2 (the planner's edge model, planner/error_model/
    measurement_noise.py, darkens the image by (8/N)^2 at a fixed exposure), rounded to 0.1 us."""
    return round(float(exposure_us) * (float(f_number) / float(ref_f_number)) ** 2, 1)


class DeviceSteps:
    """Mixin of RunEngine: what its device handlers use of the engine's state."""
    cell: Any
    measure: Callable | None
    arm_pose: np.ndarray | None
    lens_ready: bool
    plc_rest_outputs: dict | None
    plc_outputs_seen: dict | None = None    # the station outputs as the PLC held them before the last rest
    _moved: list
    lens_f_number: float | None = None      # the f-number the lens read back at its last set_lens

    def _mark_moved(self, dev) -> None:
        if not any(d is dev for d in self._moved):
            self._moved.append(dev)

    # ------------------------------------------------------------------ recovery work
    def _connect_all(self) -> None:
        for name, code in (("robot", RC.FAULT_ROBOT_CONNECTION), ("lens", RC.FAULT_LENS),
                           ("camera", RC.FAULT_CAMERA), ("plc", RC.FAULT_PLC)):
            dev = getattr(self.cell, name)
            try:
                dev.connect()
            except Exception as e:
                raise StepFault(code, f"{name} connect failed: {e}", device=name) from e

    def _clear_robot(self) -> None:
        robot = self.cell.robot
        try:
            st = robot.state()
            if st.protective_stop:
                robot.recover()
        except Exception as e:
            raise StepFault(self._robot_code(e), f"robot recovery failed: {e}", device="robot") from e

    def _init_lens(self) -> None:
        """The lens start-up sequence, once after start and after every Clear or lens fault."""
        if self.lens_ready:
            return
        try:
            self.cell.lens.initialize()
        except DeviceTimeout as e:
            raise StepFault(RC.FAULT_LENS_TIMEOUT, f"lens initialisation: {e}", device="lens") from e
        except Exception as e:
            raise StepFault(RC.FAULT_LENS, f"lens initialisation: {e}", device="lens") from e
        self.lens_ready = True

    def _locate_arm(self) -> None:
        robot = self.cell.robot
        try:
            self._check_robot_ready(robot.state())
            self.arm_pose = np.asarray(robot.pose(), dtype=float)
        except StepFault:
            raise
        except Exception as e:
            raise StepFault(self._robot_code(e), f"cannot locate the arm: {e}", device="robot") from e

    # ------------------------------------------------------------------ handlers
    @staticmethod
    def _check_robot_ready(st) -> None:
        if not st.connected:
            raise StepFault(RC.FAULT_ROBOT_CONNECTION, f"robot not connected (mode {st.mode})", device="robot")
        if st.emergency_stop:
            raise StepFault(RC.FAULT_EMERGENCY_STOP, "robot in emergency stop", device="robot")
        if st.protective_stop:
            raise StepFault(RC.FAULT_PROTECTIVE_STOP, "robot in protective stop", device="robot")

    def _robot_code(self, e: BaseException) -> ResultCode:
        if isinstance(e, DeviceConnectionError):
            return RC.FAULT_ROBOT_CONNECTION
        try:
            st = self.cell.robot.state()
        except Exception:
            return RC.FAULT_ROBOT_CONNECTION
        if not st.connected:
            return RC.FAULT_ROBOT_CONNECTION
        if st.emergency_stop:
            return RC.FAULT_EMERGENCY_STOP
        if st.protective_stop:
            return RC.FAULT_PROTECTIVE_STOP
        if isinstance(e, DeviceTimeout):
            return RC.FAULT_ROBOT_TIMEOUT
        return RC.FAULT_ROBOT

    def _move(self, base_T_tcp, *, speed, acceleration, timeout, tol_mm, tol_rad):
        robot = self.cell.robot
        target = np.asarray(base_T_tcp, dtype=float)
        try:
            self._check_robot_ready(robot.state())
            self.arm_pose = np.asarray(robot.pose(), dtype=float)     # where is it, before moving
            self._mark_moved(robot)
            reached = np.asarray(robot.move_to(target, speed, acceleration, timeout), dtype=float)
        except StepFault:
            raise
        except Exception as e:
            raise StepFault(self._robot_code(e), f"move failed: {e}", device="robot") from e
        self.arm_pose = reached
        dt, dr = pose_distance(target, reached)      # mm, rad
        if not (dt <= tol_mm and dr <= tol_rad):
            raise StepFault(RC.FAULT_POSE_VERIFY,
                            f"reached pose off by {dt:.4f} mm / {dr:.5f} rad "
                            f"(tolerance {tol_mm} mm / {tol_rad} rad)", device="robot")
        return reached

    def _set_lens(self, focus_counts, *, f_number, step, focus_tol, f_number_tol):
        lens = self.cell.lens
        self._mark_moved(lens)
        try:
            got = int(lens.set_focus(int(focus_counts)))
            if abs(got - int(focus_counts)) > focus_tol:
                raise StepFault(RC.FAULT_LENS, f"focus read back {got} counts, asked {focus_counts} "
                                               f"(tolerance {focus_tol})", device="lens")
            pos = lens.set_aperture(f_number=f_number) if f_number is not None else lens.set_aperture(step=step)
        except StepFault:
            raise
        except DeviceTimeout as e:
            raise StepFault(RC.FAULT_LENS_TIMEOUT, f"lens: {e}", device="lens") from e
        except Exception as e:
            raise StepFault(RC.FAULT_LENS, f"lens: {e}", device="lens") from e
        if step is not None and pos.aperture_step != step:
            raise StepFault(RC.FAULT_LENS, f"aperture read back step {pos.aperture_step}, asked {step}",
                            device="lens")
        if f_number is not None and abs(pos.f_number - f_number) > f_number_tol * f_number:
            raise StepFault(RC.FAULT_LENS, f"aperture read back f/{pos.f_number:g}, asked f/{f_number:g}",
                            device="lens")
        self.lens_f_number = float(pos.f_number)
        return pos

    def _capture(self, *, timeout, black_level, min_std, exposure_us=None, exposure_f_number=None):
        camera = self.cell.camera
        try:
            n = self.lens_f_number
            if exposure_us is not None and exposure_f_number is not None and n is not None:
                want = exposure_at_f_number(exposure_us, exposure_f_number, n)
                if want != getattr(camera, "exposure_us", None):
                    camera.configure(want, float(getattr(camera, "gain_db", 0.0)))
            frame = camera.capture(timeout)
        except DeviceTimeout as e:
            raise StepFault(RC.FAULT_CAMERA_TIMEOUT, f"camera: {e}", device="camera") from e
        except DeviceError as e:
            bad = getattr(e, "code", None) in BAD_FRAME_CODES     # the backend's own frame checks
            raise StepFault(RC.FAULT_BAD_FRAME if bad else RC.FAULT_CAMERA, f"camera: {e}",
                            device="camera") from e
        except Exception as e:
            raise StepFault(RC.FAULT_CAMERA, f"camera: {e}", device="camera") from e
        try:
            check_frame(frame, black_level, min_std)
        except ValueError as e:
            raise StepFault(RC.FAULT_BAD_FRAME, str(e), device="camera") from e
        return frame

    def _measure(self, frame, setting):
        if self.measure is None:
            raise StepFault(RC.FAULT_INTERNAL, "no measure routine given to the engine")
        try:
            out = self.measure(frame, setting)
            if isinstance(out, (list, tuple)):
                out = {m.entity: m for m in out}
            if not isinstance(out, dict):
                raise TypeError(f"measure returned {type(out).__name__}, not a dict")
            return out
        except Exception as e:
            raise StepFault(RC.FAULT_MEASUREMENT, f"measure: {type(e).__name__}: {e}") from e

    def _decide(self, measured_mm, spec, error):
        dist = getattr(error, "distribution", error)
        return decision.decide(measured_mm, spec.nominal_mm, spec.tolerance_mm, spec.threshold, dist)

    def _plc_call(self, fn, *args):
        try:
            return fn(*args)
        except DeviceTimeout as e:
            raise StepFault(RC.FAULT_PLC_TIMEOUT, f"plc: {e}", device="plc") from e
        except Exception as e:
            raise StepFault(RC.FAULT_PLC, f"plc: {e}", device="plc") from e

    def _clear_plc_outputs(self) -> None:
        if self.plc_rest_outputs:
            try:                    # what the PLC's memory held (restart recovery's echo), best effort
                self.plc_outputs_seen = dict(self.cell.plc.read_many(list(self.plc_rest_outputs)))
            except Exception:
                self.plc_outputs_seen = None
            self._write(self.plc_rest_outputs)

    def _read(self, signal):
        return self._plc_call(self.cell.plc.read, signal)

    def _read_many(self, signals):
        return self._plc_call(self.cell.plc.read_many, list(signals))

    def _write(self, values: dict):
        plc = self.cell.plc
        for name, value in values.items():
            self._plc_call(plc.write, name, value)
