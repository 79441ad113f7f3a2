"""The engine's ``measure(frame, setting)`` built on controller.measure.edges.measure_edges.

``make_measure(entities, camera, tcp_T_cam, base_T_part, focus_distance_mm=..., ...)``
returns the callable the engine takes (controller/sequencer/engine.py: ``measure(frame, setting) ->
{entity: EntityMeasurement}``). For each setting it forms the planned pose
``cam_T_part = (base_T_tcp tcp_T_cam)^-1 base_T_part`` from the setting's planned
``base_T_tcp``, the image distance from the lens focus (thin lens from the focus distance
the calibration gives for ``setting.focus_counts``), predicts the entities' image segments,
and measures them. With the part mesh (``part``, a planner.mesh.PartMesh), each entity
endpoint also gets the CAD's feature edges that meet it and are visible from the planned pose
as candidate adjacent edges (controller/measure/corners.py), so endpoints are corners
(intersections of fitted lines) rather than the extent of the edge response; computed once
per setting. A frame of the wrong size is a failed record for every entity (the
engine then fails safe), not an exception.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from controller.measure.calibrated import CalibratedCamera, thin_lens_image_distance
from controller.measure.corners import adjacent_candidates
from controller.measure.edges import MeasureInputError, MeasureOptions, measure_edges, targets_from_cad
from controller.measure.fiducial_clear import clear_candidates, marker_outlines
from controller.measure.records import EntityMeasurement
from planner.geometry import invert


def plan_targets(ents, names, cam_T_part, K, shape, *, part=None, adjacent_edges=(), keep_out=None):
    """EdgeTargets of the entities ``names`` at the planned pose. ents: [(name, A, B)] (all the
    recipe's entities: they also serve as adjacent edges). With the part mesh, its visible,
    image-clipped feature edges are the corner candidates (an entity's full far end may be
    hidden or off the image); without, corners come from the entities and ``adjacent_edges``.
    ``keep_out``: image outlines (the fixture's markers) the candidates are cut clear of
    (controller/measure/fiducial_clear.py)."""
    targets = [t for t in targets_from_cad(ents, cam_T_part, K, adjacent_edges=adjacent_edges,
                                           corners=part is None) if t.name in names]
    if part is not None:
        cands = adjacent_candidates(part, [e for e in ents if e[0] in names], cam_T_part, K, shape)
        targets = [dataclasses.replace(t, corners1_px=cands[t.name][0][0], corners2_px=cands[t.name][0][1],
                                       off_square_deg=cands[t.name][1]) for t in targets]
    if keep_out:
        targets = [dataclasses.replace(t, corners1_px=clear_candidates(t.p1_px, t.corners1_px, keep_out),
                                       corners2_px=clear_candidates(t.p2_px, t.corners2_px, keep_out))
                   for t in targets]
    return targets


def make_measure(entities: dict, camera, tcp_T_cam, base_T_part, *,
                 focus_distance_mm: Callable | None = None, adjacent_edges=(), part=None,
                 options: MeasureOptions | None = None, calibration=None, fiducials=None) -> Callable:
    """entities: {name: (A (3,), B (3,))} in the part frame (mm); camera: CameraModel;
    tcp_T_cam: hand-eye; base_T_part: fixture; focus_distance_mm(setting) -> D (mm), e.g.
    ``lambda s: calibration.distance_from_counts(s.focus_counts)`` (None: the camera's d);
    part: the PartMesh for the corner candidates (None: corners only between entities and
    ``adjacent_edges``); calibration: the cell's camera.calibration (drivers CameraCalibration):
    its camera matrix, and the frame undistorted (controller/measure/calibrated.py); None: the
    camera's nominal pinhole; fiducials: the cell's fixture markers (controller/measure/fiducial_pose.py
    Fiducials): each frame's pose from them by PnP in place of the arm's (:func:`image_pose`)."""
    tcp_T_cam = np.asarray(tcp_T_cam, float)
    base_T_part = np.asarray(base_T_part, float)
    ents = [(n, np.asarray(a, float), np.asarray(b, float)) for n, (a, b) in entities.items()]
    f = camera.focal_length_mm
    shape = (camera.height_px, camera.width_px)
    cache: dict = {}
    cal = CalibratedCamera(calibration, f, (camera.width_px, camera.height_px)) if calibration is not None else None

    def measure(frame, setting) -> dict:
        names = list(setting.entities)
        cam_T_part = invert(np.asarray(setting.base_T_tcp, float) @ tcp_T_cam) @ base_T_part
        if focus_distance_mm is None:
            d = camera.d
        else:
            D = float(focus_distance_mm(setting))
            d = thin_lens_image_distance(f, D)                   # thin lens; focused at infinity: d = f
        K = camera.intrinsics(d) if cal is None else cal.intrinsics(d)
        image = frame.image if cal is None else cal.undistort(frame.image, K)
        unknown = [n for n in names if n not in entities]
        fp, flag = None, None
        if fiducials is not None:
            fp, flag = image_pose(image, fiducials, K, cam_T_part)
            if fp is None and fiducials.on_too_few == "fail":
                return {n: EntityMeasurement.failed(f"image-referenced pose: {flag}; the arm's pose is not used "
                                                    f"(fiducials.on_too_few: fail)", entity=n,
                                                    pose_source="none") for n in names}
            cam_T_part = cam_T_part if fp is None else fp.cam_T_part
        key = (cam_T_part.tobytes(), K.tobytes(), tuple(names))
        targets = cache.get(key)
        if targets is None:
            # with the mesh, its visible, image-clipped feature edges are the corner candidates
            # (an entity's full far end may be hidden or off the image)
            keep_out = None if fp is None else marker_outlines(fiducials, cam_T_part, K)
            targets = plan_targets(ents, names, cam_T_part, K, shape, part=part, adjacent_edges=adjacent_edges,
                                   keep_out=keep_out)
            if len(cache) > 64:
                cache.clear()
            cache[key] = targets
        out = {n: EntityMeasurement.failed(f"entity {n!r} has no CAD line", entity=n) for n in unknown}
        try:
            out.update(measure_edges(image, targets, K, cam_T_part, options=options,
                                     expected_shape=(camera.height_px, camera.width_px)))
        except MeasureInputError as exc:
            out.update({t.name: EntityMeasurement.failed(str(exc), entity=t.name) for t in targets})
        if fiducials is not None:
            out = {n: _with_pose_record(m, fp, flag, K, entities.get(n)) for n, m in out.items()}
        return out

    return measure


def image_pose(image, fiducials, K, planned_cam_T_part):
    """(FiducialPose or None, why) of one frame: its camera pose by PnP from the fixture's
    markers (controller/measure/fiducial_pose.py), started at the planned pose; None and the
    reason when too few corners are found or the PnP fails."""
    from controller.measure.fiducial_pose import fiducial_pose

    try:
        return fiducial_pose(image, fiducials, K, guess=planned_cam_T_part, min_corners=fiducials.min_corners), None
    except ValueError as exc:
        return None, str(exc)


def _with_pose_record(m: EntityMeasurement, fp, flag, K, cad) -> EntityMeasurement:
    """The entity's record with where its pose came from: ``pose_source`` fiducials (corners,
    markers, reprojection RMS, and ``pose_length_sd_mm``, the PnP covariance propagated to the
    length) or reported_pose (the arm's, with ``pose_flag``, the reason)."""
    from controller.measure.fiducial_pose import length_sd_from_pose

    q = dict(m.quality)
    if fp is None:
        q.update(pose_source="reported_pose", pose_flag=flag)
    else:
        q.update(pose_source="fiducials", fiducial_corners=fp.corners, fiducial_markers=list(fp.markers),
                 fiducial_rms_px=fp.rms_px)
        if m.usable and cad is not None and "p1_px" in q:
            q["pose_length_sd_mm"] = length_sd_from_pose(fp, q["p1_px"], q["p2_px"], K, *cad)
    return dataclasses.replace(m, quality=q)
