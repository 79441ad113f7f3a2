"""Candidate assessment (planner.coverage, step 2): for every candidate camera pose and
entity the error model's P and every constraint's margin; the entities each candidate
covers at the threshold; why an entity no candidate covers is not measured; the plan's
per-entity record of a chosen candidate."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.geometry import invert

SENSOR_BORDER_PX = 4.0
"""How far inside the sensor a candidate's endpoints must be. The measurement fails an endpoint
closer to the image border than its ``border_px`` (2 px) plus two blur sd
(controller/measure/edges.py ``_check_border``); 4 px covers a blur sd up to 1 px. With 0 the
planner chose views the measurement then failed at every look (the pocket block's height,
endpoint 1 within 3 px of the border, once the set cover broke ties on P differently)."""

PER_ENTITY = ("resolution", "sensor", "focus", "visibility", "contrast", "lens")
NE = len(PER_ENTITY)
PER_POSE = ("reach", "clearance")
_FREE = 1e3      # margin of a pass/fail test that passes (never reported as binding)


@dataclass
class Assessment:
    """Candidates assessed: probability (N, k), margins (N, k, c) (<= 0 holds; scaled),
    names (c,), errors (planner.error_model.models.EntityErrors), joints (N,) list of IK solutions;
    form_sd (N, k): the ``part_form`` budget term (object mm, planner/part_form.py) and
    form_probability (N, k): P with it convolved in (:func:`form_probability`); None when the
    recipe has no process spread."""

    probability: np.ndarray
    margins: np.ndarray
    names: tuple
    errors: object
    joints: list
    form_sd: np.ndarray | None = None
    form_probability: np.ndarray | None = None
    corner: np.ndarray | None = None     # (N, k) bool, False: refused by planner/corner_view.py

    @property
    def feasible(self) -> np.ndarray:
        ok = np.all(self.margins <= 0, axis=-1)
        return ok if self.corner is None else ok & self.corner


def assess(cam_T_part, recipe, *, visibility_model=None, cell=None, part_points=None, model=None,
           model_kw=None, chunk: int = 512, threshold: float | None = None,
           lens_tables: dict | None = None, part_form: bool = False) -> Assessment:
    """Per candidate pose and entity: P (recipe's error model) and every constraint's margin.

    Margins (scaled like planner.optimize.problem, <= 0 holds): resolution, sensor (the entity's
    endpoints on the sensor), focus (the entity alone within the depth of field at the
    recipe's f-number), visibility (exact ray casting: -1000 visible, +1 hidden), contrast
    (planner.contrast: the predicted radiance difference across the edge under the camera's
    head-light against requirements.min_edge_contrast, scaled by it), reach (the
    camera and the flange stay above the fixture plane -- the part's lowest point -- by half
    the camera body's width, and the arm reaches the pose within its joint limits: -1000 / +1), clearance ((required -
    actual) / 10 mm between the camera body and the part's surface samples). Reach and
    clearance are only computed (with a ``threshold``) where some entity satisfies the
    other constraints with P >= threshold; elsewhere they are 0 (not checked).
    ``part_form``: also the ``part_form`` term and P with it (Assessment.form_sd,
    .form_probability; a second error-model evaluation), for the form-aware cover.
    """
    from planner.mesh import mesh_from_recipe

    part = mesh_from_recipe(recipe)

    T = np.asarray(cam_T_part, float).reshape(-1, 4, 4)
    N, k = T.shape[0], recipe.endpoints[0].shape[0]
    names: tuple[str, ...] = PER_ENTITY + PER_POSE
    M = np.full((N, k, len(names)), -_FREE)
    P = np.zeros((N, k))
    form = _form_terms(T, recipe) if part_form else None
    PF = None if form is None else np.zeros((N, k))
    errs = []
    fid = getattr(cell, "fiducials", None)     # image-referenced settings: planner/fiducial_assess.py
    if fid is not None:
        from planner.fiducial_assess import apply_fiducials, without_robot_error
        recipe_err = without_robot_error(recipe)
    for s in range(0, N, chunk):
        Ts = T[s:s + chunk]
        sl = slice(s, s + Ts.shape[0])
        lohi = _contrast_range(Ts, recipe, part)
        M[sl, :, :NE] = _entity_margins(Ts, recipe, part, visibility_model, lens_tables, lohi)
        E = _chunk_errors(Ts, recipe if fid is None else recipe_err, part, model, model_kw,
                          None if lohi is None else lohi[0])
        P[sl] = np.nan_to_num(E.probability)
        if PF is not None and form is not None:
            PF[sl] = form_probability(Ts, recipe, E, form[sl], model, model_kw, P[sl])
        errs.append(E)
    if fid is not None:     # the markers' constraint; P with the PnP pose's term in place of the arm's
        fid_margin, pnp_sd = apply_fiducials(T, recipe, part, M[:, :, :NE], fid)
        fin = np.isfinite(pnp_sd)
        P = np.where(fin, form_probability(T, recipe_err, _concat_errors(errs), np.where(fin, pnp_sd, 0.0), P=P), 0.0)
    joints: list = [None] * N
    if cell is not None:
        joints = _pose_margins(M, P, T, cell, part_points, threshold)
    if fid is not None:
        M, names = np.concatenate([M, np.broadcast_to(fid_margin[:, None, None], (N, k, 1))], axis=-1), names + ("fiducials",)
    return Assessment(P, M, names, _concat_errors(errs), joints, form, PF)


def _form_terms(T, recipe) -> np.ndarray | None:
    """(N, k) the ``part_form`` term (object mm) of every entity at poses T, or None when no
    entity has a process spread (the term is 0 everywhere)."""
    from planner.part_form import part_form_sd_batch

    sd = [recipe.process_sd(j) for j in range(len(recipe.entities))]
    if not any(v is not None and v > 0 for v in sd):
        return None
    A, B = recipe.endpoints
    return part_form_sd_batch(T, A, B, sd)


def form_sigma_px(Ts, recipe, form_sd) -> np.ndarray:
    """(n, k) the sub-pixel sd per endpoint coordinate that adds the ``part_form`` term's
    variance to the length error: the sub-pixel kernel's length variance is
    2 sigma^2 (rx^2 cos^2 gamma + ry^2 sin^2 gamma) (planner.error_model.quantization), the
    term in sensor mm is form_sd x image length / object length. inf where the entity is not
    imaged (or the term is)."""
    from planner.error_model.frames import nominal_image

    A, B = recipe.endpoints
    cam = recipe.camera
    im = nominal_image(Ts, A, B, cam, 0.5)
    L_obj = np.linalg.norm(B - A, axis=1)
    rx, ry = cam.pixel_pitch_mm
    c = rx * rx * np.cos(im.gamma) ** 2 + ry * ry * np.sin(im.gamma) ** 2
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):     # -> inf where not imaged
        s_img = np.asarray(form_sd, float) * im.L / L_obj[None, :]
        sig = s_img / np.sqrt(2.0 * c)
    return np.where(im.L > 0, np.nan_to_num(sig, nan=np.inf), np.inf)


def form_probability(Ts, recipe, E, form_sd, model=None, model_kw=None, P=None) -> np.ndarray:
    """(n, k) P(|eps + f| <= dL) with f ~ N(0, form_sd^2) the ``part_form`` term, independent
    of the error model's eps. Sub-pixel and edge noise: exact, by the error model itself with
    the endpoint sd raised so its Gaussian kernel carries the term's variance
    (:func:`form_sigma_px`). Pixel noise (no Gaussian endpoint kernel to widen): the error model's P
    times the ratio of the two Gaussian probabilities with the model's mean and sd, with and
    without the term."""
    from scipy.special import ndtr

    from planner.error_model import models as error_models

    noise = recipe.planner.measurement_noise
    P = np.nan_to_num(E.probability) if P is None else P
    fs = np.asarray(form_sd, float)
    if noise.model == "pixel":
        m = np.nan_to_num(E.mean_mm)
        sd = np.sqrt(np.maximum(np.nan_to_num(E.mse_mm2) - m * m, 0.0))
        s_img = fs * E.image_length_mm / np.linalg.norm(recipe.endpoints[1] - recipe.endpoints[0], axis=1)
        dL = E.dL_mm

        def gp(s):
            s = np.maximum(s, 1e-12)
            return ndtr((dL - m) / s) - ndtr((-dL - m) / s)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.nan_to_num(gp(np.hypot(sd, s_img)) / gp(sd))
        return np.clip(P * ratio, 0.0, 1.0)
    base = E.extra.get("sigma_px") if noise.model == "edge" else None
    base = np.full(P.shape, noise.sigma_px) if base is None else np.asarray(base, float)
    sig = np.minimum(np.hypot(base, form_sigma_px(Ts, recipe, fs)), SIGMA_CAP_PX)
    m = model or recipe.planner.model
    A, B = recipe.endpoints
    Ef = error_models.evaluate(Ts, A, B, recipe.camera, recipe.pose_error, noise, recipe.accuracy_for(), model=m,
                               **({"rng": recipe.planner.seed, "samples": 20_000} if m == "montecarlo" else {}),
                               sigma_px=sig, **(model_kw or {}))
    return np.where(fs > 0, np.minimum(np.nan_to_num(Ef.probability), P), P)


def _contrast_range(Ts, recipe, part):
    """planner.contrast.edge_contrast_range at poses Ts, once for both of its uses in a chunk
    (the contrast margin and the edge noise model's sd), or None when neither needs it."""
    if part is None or not (recipe.requirements.min_edge_contrast > 0
                            or recipe.planner.measurement_noise.model == "edge"):
        return None
    from planner.contrast import edge_contrast_range
    A, B = recipe.endpoints
    return edge_contrast_range(Ts, A, B, part)


def _entity_margins(Ts, recipe, part, visibility_model, lens_tables, lohi) -> np.ndarray:
    """(n, k, NE) scaled margins of the per-entity constraints (PER_ENTITY) at poses Ts; a
    constraint the recipe does not set (no visibility model, no mesh or contrast, no lens
    tables) passes (-_FREE). ``lohi``: the contrast range at Ts (:func:`_contrast_range`, not
    None where the recipe sets a contrast). See :func:`assess`."""
    from planner import constraints as cons
    from planner.contrast import margin_from_range

    A, B = recipe.endpoints
    cam = recipe.camera
    req = recipe.requirements
    w = cons.min_image_length_mm(cam, req.min_image_length_mm)
    M = np.full((Ts.shape[0], A.shape[0], NE), -_FREE)
    for j in range(A.shape[0]):
        a, b = A[j:j + 1], B[j:j + 1]
        dd = cons.image_distance_for(Ts, a, b, cam)
        M[:, j, 0] = cons.resolution_margin(Ts, a, b, cam, req.min_feature_mm, req.min_image_length_mm,
                                            dd)[:, 0] / w
        M[:, j, 1] = cons.sensor_margin(Ts, a, b, cam, dd, SENSOR_BORDER_PX)[:, 0] / 50.0
        fn, ff = cons.focus_margins(Ts, a, b, cam)
        M[:, j, 2] = np.maximum(fn, ff) / 100.0
    if visibility_model is not None:
        M[:, :, 3] = np.where(visibility_model.visible(Ts), -_FREE, 1.0)
    if part is not None and req.min_edge_contrast > 0:
        M[:, :, 4] = margin_from_range(lohi[0], lohi[1], req.min_edge_contrast)
    if lens_tables is not None:
        M[:, :, 5] = _lens_margin(Ts, A, B, cam, lens_tables)
    return M


def _chunk_errors(Ts, recipe, part, model, model_kw, contrast=None):
    """The recipe's error model (or ``model``) at poses Ts for all entities, with the edge
    noise model's sd per pose and entity (kept in ``extra["sigma_px"]``); ``contrast``: the
    edge contrast at Ts when the caller has it (:func:`edge_sigma`)."""
    from planner.error_model import models as error_models

    A, B = recipe.endpoints
    sig = (edge_sigma(Ts, recipe, part, contrast=contrast) if recipe.planner.measurement_noise.model == "edge"
           else None)
    E = error_models.evaluate(Ts, A, B, recipe.camera, recipe.pose_error, recipe.planner.measurement_noise,
                              recipe.accuracy_for(), model=model or recipe.planner.model,
                              **({"rng": recipe.planner.seed, "samples": 20_000}
                                 if (model or recipe.planner.model) == "montecarlo" else {}),
                              sigma_px=sig, **(model_kw or {}))
    if sig is not None:
        E.extra["sigma_px"] = sig
    return E


def _pose_margins(M, P, T, cell, part_points, threshold) -> list:
    """Fill the per-pose margins (PER_POSE: reach, clearance) of M in place where some entity
    satisfies the per-entity constraints (and, with a ``threshold``, P >= threshold); 0
    (not checked) elsewhere. -> per pose its IK solutions within limits (None: not checked)."""
    from planner.kinematics import ClearanceChecker
    from planner.kinematics_batch import solutions_within_limits_batch

    N = T.shape[0]
    joints: list = [None] * N
    useful = np.all(M[:, :, :NE] <= 0, axis=-1)
    if threshold is not None:
        useful &= P >= threshold
    live = np.flatnonzero(np.any(useful, axis=1))
    # the part stands on the fixture plane (its lowest point): camera and flange stay above it
    floor = (float(np.min((cell.base_T_part[:3, :3] @ np.asarray(part_points, float).T)[2]
                          + cell.base_T_part[2, 3])) if part_points is not None
             else float(cell.base_T_part[2, 3]))
    # the flange poses as planner.kinematics.reachable takes them, all live poses at once
    base_T_cam = cell.base_T_part @ invert(T[live])
    base_T_tcp = base_T_cam @ invert(cell.tcp_T_cam)
    above = np.minimum(base_T_cam[:, 2, 3], base_T_tcp[:, 2, 3]) >= floor + 0.5 * max(cell.camera_body_mm[:2])
    sols = iter(solutions_within_limits_batch(base_T_tcp[above], cell.arm))
    for i, up in zip(live, above):
        s = next(sols) if up else np.empty((0, 6))
        M[i, :, NE] = -_FREE if len(s) else 1.0
        joints[i] = s
    # poses where no entity is measurable anyway are not checked (margin 0: unknown)
    M[np.setdiff1d(np.arange(N), live), :, NE:] = 0.0
    if part_points is not None and live.size:
        need = cell.clearance_mm
        clr = ClearanceChecker(part_points, cell.camera_body_mm).clearance(T[live], need)
        M[live, :, NE + 1] = ((need - clr) / 10.0)[:, None]
    return joints


SIGMA_CAP_PX = 100.0    # an edge without contrast: the edge model's sd is capped here (P ~ 0)


def edge_sigma(cam_T_part, recipe, part=None, *, entities=None, image_distance_mm=None, f_number=None,
               exposure_scale=None, contrast=None):
    """The ``edge`` noise model's sd (px per endpoint coordinate) for N poses and the
    recipe's entities (or ``entities``, indices): contrast from planner.contrast (the
    fallback ``contrast`` where no mesh or no two-face edge predicts it; an edge whose
    contrast vanishes or flips polarity gets SIGMA_CAP_PX), the entity's image length, and
    the blur: with the setting's optics (``image_distance_mm``, ``f_number``) the circle of
    confusion at the entity's endpoints (the larger), else the camera's allowed blur circle
    (the depth-of-field limit every candidate satisfies: conservative). The exposure: the
    setting's ``exposure_scale`` (x the cell's exposure), else the recipe's policy for an
    unknown pose (planner/exposure.py candidate_exposure_scale; ``fixed``: 1). ``contrast``:
    planner.contrast.edge_contrast at these poses and entities when the caller has it. -> (N, k)."""
    from planner.error_model.measurement_noise import blur_px_at, edge_sigma_px
    from planner.error_model.models import image_lengths_px
    from planner.geometry import apply

    T = np.asarray(cam_T_part, float).reshape(-1, 4, 4)
    A, B = recipe.endpoints
    if entities is not None:
        A, B = A[list(entities)], B[list(entities)]
    cam = recipe.camera
    noise = recipe.planner.measurement_noise
    Lpx = image_lengths_px(T, A, B, cam)
    if part is not None:
        from planner.contrast import edge_contrast
        c = edge_contrast(T, A, B, part) if contrast is None else np.asarray(contrast, float)
        c = np.where(np.isinf(c), noise.contrast, c)
    else:
        c = np.full(Lpx.shape, noise.contrast)
    pitch = float(np.mean(cam.pixel_pitch_mm))
    N = cam.f_number if f_number is None else float(f_number)
    if exposure_scale is None:
        from planner.exposure import candidate_exposure_scale
        exposure_scale = candidate_exposure_scale(N, noise)
    if image_distance_mm is None:
        blur = np.full(Lpx.shape, cam.c / 4.0 / pitch)
    else:
        za = apply(T[:, None], A[None])[..., 2]
        zb = apply(T[:, None], B[None])[..., 2]
        blur = np.maximum(blur_px_at(za, cam.focal_length_mm, image_distance_mm, N, pitch),
                          blur_px_at(zb, cam.focal_length_mm, image_distance_mm, N, pitch))
    sig = edge_sigma_px(Lpx, np.where(c > 0, c, 0.0), blur, N, noise, exposure_scale)
    return np.minimum(sig, SIGMA_CAP_PX)


def _lens_margin(T, A, B, cam, lens_tables) -> np.ndarray:
    """(N, k) scaled margin (<= 0 holds) of each entity's own focus distance (seed 002 eq. 11)
    against the range the lens's focus table covers: (outside by mm) / 100."""
    from planner import optics
    D = np.asarray([row[1] for row in lens_tables["focus"]], float)
    lo, hi = float(D.min()), float(D.max())
    out = np.empty((T.shape[0], A.shape[0]))
    for j in range(A.shape[0]):
        fd = optics.solve_optics(T, A[j:j + 1], B[j:j + 1], cam).focus_distance_mm
        out[:, j] = np.where(np.isfinite(fd), np.maximum(lo - fd, fd - hi) / 100.0, 1.0)
    return out


def _concat_errors(errs):
    if len(errs) == 1:
        return errs[0]
    from planner.error_model.models import EntityErrors
    cat: dict[str, Any] = {f: np.concatenate([getattr(e, f) for e in errs]) for f in
           ("image_length_mm", "image_length_px", "dL_mm", "mean_mm", "mse_mm2", "probability", "p_lost",
            "total_mse_mm2", "measurable")}
    return EntityErrors(errs[0].model, **cat)


def _focus_ok(T, A, B, camera) -> bool:
    from planner import constraints as cons
    fn, ff = cons.focus_margins(T[None], A, B, camera)
    return bool(fn[0] <= 0 and ff[0] <= 0)


FORM_BAND_P = 0.02    # where no candidate meets the threshold with part_form: how far below the best


def covered_sets(asm: Assessment, T, recipe, threshold: float) -> np.ndarray:
    """covers (N, k): entity j measured at candidate i (constraints hold and P >= threshold),
    with the entities of one candidate jointly in focus (the depth of field must hold them
    all: entities are dropped, farthest from the set's median depth first, until it does).

    With the ``part_form`` term (``asm.form_probability``) a candidate must also meet the
    threshold with the term convolved in; for an entity that no candidate meets it for,
    it must come within FORM_BAND_P of the best such P (the view that reads the least of
    the part's form; its capability record then shows TUR < 1/k: docs/planning.md)."""
    A, B = recipe.endpoints
    C = asm.feasible & (asm.probability >= threshold)
    if asm.form_probability is not None:
        best = np.max(np.where(C, asm.form_probability, -1.0), axis=0)
        C &= asm.form_probability >= np.minimum(threshold, best - FORM_BAND_P)[None, :]
    multi = np.flatnonzero(C.sum(axis=1) >= 2)
    for i in multi:
        S = list(np.flatnonzero(C[i]))
        Xa = (T[i, :3, :3] @ A[S].T).T + T[i, :3, 3]
        Xb = (T[i, :3, :3] @ B[S].T).T + T[i, :3, 3]
        zc = 0.5 * (Xa[:, 2] + Xb[:, 2])
        while len(S) >= 2 and not _focus_ok(T[i], A[S], B[S], recipe.camera):
            med = np.median(zc)
            drop = int(np.argmax(np.abs(zc - med)))
            C[i, S[drop]] = False
            del S[drop]
            zc = np.delete(zc, drop)
    return C


def binding_constraint(asm: Assessment, j: int, threshold: float) -> tuple[str, float, str]:
    """Why entity j cannot be measured: (binding constraint, best P, reason)."""
    feas = asm.feasible[:, j]
    P = asm.probability[:, j]
    if asm.corner is not None and not asm.corner[:, j].all():     # the cover's re-choice refused them all
        bad = ~asm.corner[:, j]
        best = float(P[bad].max())
        return "corner", best, (f"the {int(bad.sum())} settings chosen for it show no adjacent edge for a corner "
                                "(nor a square corner for the extent model) at an endpoint "
                                f"(best P there {best:.4f}; planner/corner_view.py)")
    if feas.any():
        best = float(P[feas].max())
        return "probability", best, (f"best P = {best:.4f} below the threshold {threshold} at every setting "
                                     "that satisfies the constraints")
    bad = asm.margins[:, j, :] > 0
    alone = bad & (bad.sum(axis=1, keepdims=True) == 1) & (P >= threshold)[:, None]
    if alone.any():
        # the constraint that by itself rules out the most settings where P would be enough
        counts = alone.sum(axis=0)
        c = int(np.argmax(counts))
        best = float(P[alone[:, c]].max())
        return asm.names[c], best, (f"{asm.names[c]} alone rules out {int(counts[c])} candidate settings "
                                    f"that meet the threshold otherwise (best P there {best:.4f})")
    viol = np.maximum(asm.margins[:, j, :], 0.0)
    i = int(np.argmin(viol.sum(axis=1)))
    c = int(np.argmax(viol[i]))
    return asm.names[c], float(P.max()), (f"no setting satisfies the constraints; the closest violates "
                                          f"{asm.names[c]} (scaled margin {asm.margins[i, j, c]:+.3g})")



def planned_entities(asm, i: int, ents, A, B, names) -> list:
    """The plan's per-entity record (planner.plan.PlannedEntity) of candidate ``i`` of an
    assessment for the entities ``ents``: P, the error's mean and sd (sensor mm), MSE, dL,
    image length, the binding constraint and its margin, and the object mm per image mm."""
    from planner.plan import PlannedEntity
    E = asm.errors
    out = []
    for j in ents:
        mean, mse = float(E.mean_mm[i, j]), float(E.mse_mm2[i, j])
        c = int(np.argmax(asm.margins[i, j, :NE]))
        L_img = float(E.image_length_mm[i, j])
        obj = float(np.linalg.norm(B[j] - A[j])) / L_img if L_img > 0 else float("nan")
        out.append(PlannedEntity(names[j], float(asm.probability[i, j]), mean,
                                 float(np.sqrt(max(mse - mean * mean, 0.0))), mse, float(E.dL_mm[i, j]),
                                 float(E.image_length_px[i, j]), asm.names[c], float(asm.margins[i, j, c]),
                                 object_per_image=obj))
    return out
