"""What a plan promises per entity: the tolerance-basis requirement, the error budget and
the coverage interval U95, in the part's own terms (object mm).

The requirement (docs/planning.md, "The capability record"):

- ``tolerance`` basis (default): P(|eps| <= k x tolerance_mm) >= threshold, eps the error of
  the measured object length, k = ``requirements.capability`` (default 0.25). With the
  threshold 0.95 this is U95 <= k x tolerance_mm, i.e. a test-uncertainty ratio
  TUR = tolerance_mm / U95 >= 1/k = 4 (the 4:1 rule of ANSI/NCSL Z540.3 and common
  ISO 14253-1 practice, see docs/planning.md for why this one and not VDA 5 or AIAG MSA).
- ``relative`` basis (the seeds'): dL = (1 - accuracy) x image length (seed 000 eq. 40).

The error of one entity at one setting is the planner's error model (planner.error_model)
under the recipe's robot error (seed 000 eqs. 2-3) and its measurement-noise model. The
budget splits it into independent terms, each the sd of the object-length error (mm) with
only that source on: ``robot_repeatability`` (the random part of the robot error),
``robot_systematic`` (the per-pose part), ``quantization`` (whole-pixel localisation, the
``pixel`` model), ``localisation`` (sub-pixel edge localisation), ``lens``, ``calibration``,
and ``part_form`` (the other entities' process spread moving shared corners off the CAD
line the measurement back-projects onto, planner/part_form.py).
The sources are independent, so the variances add: sd_mm^2 = sum of squares, with
``shared_sd_mm`` (robot_systematic, quantization, lens, calibration, part_form: the same on a
second look at the same setting) and ``independent_sd_mm`` (robot_repeatability, localisation).
The probability P comes from the error model, which has no part_form or calibration; U95
includes them (:func:`entity_record`).
"""
from __future__ import annotations

import math

import numpy as np

from planner.calibration_term import calibration_sd
from planner.error_model import models as error_models
from planner.model import MeasurementNoise
from planner.part_form import part_form_sd

SHARED_TERMS = ("robot_systematic", "quantization", "lens", "calibration", "part_form")
INDEPENDENT_TERMS = ("robot_repeatability", "localisation", "fiducial_pose")   # fiducial_pose: new corners each image
BUDGET_TERMS = ("robot_repeatability", "robot_systematic", "localisation", "quantization", "lens", "calibration",
                "part_form")
_NO_NOISE = MeasurementNoise("subpixel", 0.0)


def _model_for(recipe, model):
    m = model or recipe.planner.model
    return "default" if m == "montecarlo" else m     # deterministic moments; MC only checks


def _sd_img(T, a, b, camera, pose_error, noise, model, sigma_px=None):
    kw = {} if sigma_px is None else {"sigma_px": sigma_px}
    E = error_models.evaluate(T[None], a, b, camera, pose_error, noise, 0.5, model=model, **kw)
    mean, mse = float(E.mean_mm[0, 0]), float(E.mse_mm2[0, 0])
    if not (math.isfinite(mean) and math.isfinite(mse)):
        return float("nan"), E
    return math.sqrt(max(mse - mean * mean, 0.0)), E


def error_budget(cam_T_part, recipe, j: int, *, model=None, sigma_px=None, calibration=None,
                 image_distance_mm: float | None = None) -> dict:
    """Budget of entity j seen from ``cam_T_part`` (4, 4): term name -> sd (object mm).

    Each term is the error model's sd of the length error with only that source on (the
    robot terms with the recipe's PoseError.random / .systematic and no image noise; the
    image term with the recipe's noise model and no robot error), scaled from the sensor
    to the object by the entity's object length / image length. ``sigma_px``: per-entity
    sub-pixel sd override for the ``edge`` noise model (planner.error_model.measurement_noise).
    ``calibration``: the cell's calibration sd (planner.calibration_term.CalibrationSd, or a bare
    camera calibration; the ``calibration`` term, planner/calibration_term.py calibration_sd, at
    ``image_distance_mm``, default the camera's d); None: 0."""
    T = np.asarray(cam_T_part, float)
    A, B = recipe.endpoints
    a, b = A[j:j + 1], B[j:j + 1]
    cam, pe, noise = recipe.camera, recipe.pose_error, recipe.planner.measurement_noise
    m = _model_for(recipe, model)
    zero = type(pe)((0.0,) * 3, (0.0,) * 3)
    rep, E = _sd_img(T, a, b, cam, pe.random, _NO_NOISE, m)
    L_img = float(E.image_length_mm[0, 0])
    scale = recipe.entities[j].length_mm / L_img if L_img > 0 else float("nan")
    sys_, _ = _sd_img(T, a, b, cam, pe.systematic, _NO_NOISE, m)
    img, _ = _sd_img(T, a, b, cam, zero, noise, m, sigma_px)
    out = dict.fromkeys(BUDGET_TERMS, 0.0)
    out["robot_repeatability"] = rep * scale
    out["robot_systematic"] = sys_ * scale
    out["quantization" if noise.model == "pixel" else "localisation"] = img * scale
    if calibration is not None:
        d = cam.d if image_distance_mm is None else float(image_distance_mm)
        out["calibration"] = calibration_sd(T, A[j], B[j], calibration, d, cam)
    out["part_form"] = part_form_sd(T, A, B, j, [recipe.process_sd(k) for k in range(len(recipe.entities))])
    if getattr(calibration, "fiducials", None) is not None:
        out.update(fiducial_terms(T, recipe, j, calibration.fiducials, image_distance_mm))
    return out


def fiducial_terms(T, recipe, j: int, layout, image_distance_mm=None) -> dict:
    """An image-referenced setting's robot terms (planner/fiducial_view.py): the pose comes from
    the fixture's markers, so no robot displacement; ``fiducial_pose`` the PnP pose's length sd
    (inf when fewer than 4 corners are usable)."""
    from planner.fiducial_view import setting_pnp_sd
    from planner.mesh import mesh_from_recipe

    A, B = recipe.endpoints
    _, sd = setting_pnp_sd(T, A[j], B[j], layout, recipe.camera, part=mesh_from_recipe(recipe),
                           image_distance_mm=image_distance_mm)
    return {"robot_repeatability": 0.0, "robot_systematic": 0.0, "fiducial_pose": float(sd[0])}


def _no_robot(recipe):
    from planner.fiducial_assess import without_robot_error
    return without_robot_error(recipe)


def split(budget: dict) -> tuple[float, float, float]:
    """(sd_mm, shared_sd_mm, independent_sd_mm) of a budget (independent terms in quadrature)."""
    sh = math.sqrt(sum(budget.get(t, 0.0) ** 2 for t in SHARED_TERMS))
    ind = math.sqrt(sum(budget.get(t, 0.0) ** 2 for t in INDEPENDENT_TERMS))
    return math.hypot(sh, ind), sh, ind


def coverage_halfwidth(cam_T_part, recipe, j: int, p: float = 0.95, *, model=None, sigma_px=None,
                       rel_tol: float = 1e-3) -> float:
    """U_p (object mm): the smallest U with P(|eps| <= U) >= p at this pose, by the recipe's
    error model (the default model for ``montecarlo``), mean and lost endpoints included
    (a lost endpoint is a failed measurement: U is +inf when they exceed 1 - p).

    P(U) is evaluated on a geometric grid of U in one batched call (the pose repeated),
    then the bracket is narrowed by bisection to ``rel_tol``."""
    T = np.asarray(cam_T_part, float)
    A, B = recipe.endpoints
    a, b = A[j:j + 1], B[j:j + 1]
    m = _model_for(recipe, model)
    cam, pe, noise = recipe.camera, recipe.pose_error, recipe.planner.measurement_noise
    E0 = error_models.evaluate(T[None], a, b, cam, pe, noise, 0.5, model=m,
                               **({} if sigma_px is None else {"sigma_px": sigma_px}))
    L_img = float(E0.image_length_mm[0, 0])
    if not (E0.measurable[0, 0] and L_img > 0):
        return float("inf")
    scale = recipe.entities[j].length_mm / L_img

    def prob(U_obj):
        U_obj = np.atleast_1d(np.asarray(U_obj, float))
        acc = np.clip(1.0 - (U_obj / scale) / L_img, 1e-12, 1.0 - 1e-12)[:, None]
        kw = {} if sigma_px is None else {"sigma_px": np.broadcast_to(np.asarray(sigma_px, float), acc.shape)}
        E = error_models.evaluate(np.repeat(T[None], len(U_obj), 0), a, b, cam, pe, noise, acc, model=m, **kw)
        return E.probability[:, 0]

    hi_max = 0.5 * recipe.entities[j].length_mm
    grid = np.geomspace(1e-6, hi_max, 48)
    P = prob(grid)
    ok = np.flatnonzero(P >= p)
    if ok.size == 0:
        return float("inf")
    i = int(ok[0])
    lo, hi = (grid[i - 1] if i > 0 else 0.0), grid[i]
    while hi - lo > rel_tol * hi:
        mids = np.linspace(lo, hi, 10)[1:-1]
        Pm = prob(mids)
        good = np.flatnonzero(Pm >= p)
        if good.size:
            hi = mids[good[0]]
            lo = mids[good[0] - 1] if good[0] > 0 else lo
        else:
            lo = mids[-1]
    return float(hi)


def entity_record(cam_T_part, recipe, j: int, probability: float, mean_obj_mm: float, *, setting: int,
                  model=None, sigma_px=None, calibration=None, image_distance_mm: float | None = None) -> dict:
    """The capability record of entity j at a setting (docs/planning.md)."""
    e = recipe.entities[j]
    req = recipe.requirements
    bud = error_budget(cam_T_part, recipe, j, model=model, sigma_px=sigma_px, calibration=calibration,
                       image_distance_mm=image_distance_mm)
    sd, sh, ind = split(bud)
    fid = "fiducial_pose" in bud      # image-referenced: the error model without the arm, the PnP term added
    u95 = coverage_halfwidth(cam_T_part, _no_robot(recipe) if fid else recipe, j, 0.95, model=model, sigma_px=sigma_px)
    # the error model has no part_form or calibration: its U95 and the terms' (1.96 sd, Gaussian)
    # combined as the GUM combines independent components (root sum of squares; exact for zero-mean Gaussians)
    extra = math.hypot(bud["part_form"], bud["calibration"], bud.get("fiducial_pose", 0.0))
    u95 = math.hypot(u95, 1.959964 * extra) if math.isfinite(u95) else u95
    rec = {
        "setting": int(setting), "basis": req.basis, "tolerance_mm": float(e.tolerance_mm),
        "k": float(req.capability) if req.basis == "tolerance" else None,
        "requirement_mm": None, "probability": float(probability),
        "u95_mm": u95 if math.isfinite(u95) else None,
        "tur": float(e.tolerance_mm / u95) if math.isfinite(u95) and u95 > 0 else None,
        "predicted_cg": float(0.2 * 2 * e.tolerance_mm / (6 * sd)) if sd > 0 else None,
        "mean_mm": float(mean_obj_mm), "sd_mm": sd, "budget": bud,
        "shared_sd_mm": sh, "independent_sd_mm": ind,
    }
    return rec
