"""Error models: the probability that a line's measured image length is within tolerance.

Three models, one interface (:func:`evaluate`):

``paper``       seed 000 eqs. (1)-(23) and (32)-(40) as the paper intends, with the slips
                listed in docs/references.md corrected (and flagged where they are).
                First order, Gaussian displacement; ignores lost endpoints.
``montecarlo``  ground truth: displaced poses drawn (exact rotations, or the differential
                motion of eqs. 2-3), exact projection, endpoints rounded to the pixel grid
                with a random sub-pixel phase (or Gaussian sub-pixel noise), lengths
                measured; an endpoint off the sensor or behind the camera is a failed
                measurement.
``default``     all orders in the rotations, exact sensor boundaries, exact quantization
                kernel, by nested quadrature (see :func:`default_model`).

Frames: poses come in as OpenCV ``cam_T_world``. The error model works in the seed camera
frame ``C = X_cam + (0, 0, d)`` (origin at the image-plane centre, pinhole at C3 = d),
because the seeds apply the positioning error there (seed 000 eq. 3: the rotation pivots
about the camera position t, the image-plane centre). Image coordinates are OpenCV's
non-inverted ``x = d C1/(C3 - d)``, ``y = d C2/(C3 - d)`` (seed 000's u, v with the sign
flipped; lengths and length errors are identical).

Pose-error vector order everywhere: ``xi = (dpsi, dtheta, dphi, dx, dy, dz)`` (rotations
about the camera x, y, z axes, then translations), as in seed 000 eq. (7).

Where each lives: paper.py, montecarlo.py, default.py (its compiled loop default_kernel.py,
its set-up default_moments.py), shared_grid.py (quantization on one pixel grid), frames.py
(the frames, projection and nominal image), entity_errors.py (the result record). This
module is the dispatch (:func:`evaluate`) and keeps every name it has always offered.
"""
from __future__ import annotations

from planner.camera import CameraModel
from planner.error_model.entity_errors import EntityErrors
from planner.error_model.frames import displaced, displacement_rotation, image_lengths_px, image_xy, seed_frame
from planner.error_model.montecarlo import montecarlo_model, montecarlo_samples
from planner.error_model.paper import (cf_displacement, paper_entity_moments, paper_lambdas, paper_model,
                                       paper_point_moments, paper_total_mse, probability_within_cf)
from planner.error_model.shared_grid import (LATTICE_MAX_JITTER_PX, LATTICE_MAX_OFFSETS, shared_grid_atoms,
                                             shared_grid_lattice)
from planner.model import MeasurementNoise, PoseError

# the names this module has always offered (each defined in the module named above; default_model
# too, on first use: see __getattr__)
__all__ = ["LATTICE_MAX_JITTER_PX", "LATTICE_MAX_OFFSETS", "MODELS", "EntityErrors", "cf_displacement",
           "displaced", "displacement_rotation", "evaluate", "image_lengths_px", "image_xy",
           "montecarlo_model", "montecarlo_samples", "paper_entity_moments", "paper_lambdas", "paper_model",
           "paper_point_moments", "paper_total_mse", "probability_within_cf", "seed_frame", "shared_grid_atoms",
           "shared_grid_lattice"]

MODELS = ("default", "paper", "montecarlo")


def __getattr__(name: str):
    """``default_model`` on first use: its compiled kernel imports numba (about 0.5 s), which
    the paper and Monte Carlo models and the commands that only read plans do not need."""
    if name == "default_model":
        from planner.error_model.default import default_model
        return default_model
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def evaluate(cam_T_world, A, B, camera: CameraModel, pose_error: PoseError, noise: MeasurementNoise,
             accuracy: float, model: str = "default", rng=None, sigma_px=None, **kw) -> EntityErrors:
    """Evaluate an error model for N poses x k entities. See the module docstring.

    cam_T_world (N, 4, 4) or (4, 4) OpenCV; A, B (k, 3) entity endpoints in the same world
    frame (mm). accuracy: a number, or per entity (k,) / per pose and entity (N, k) (the
    tolerance basis: ``Recipe.accuracy_for``); dL = (1 - accuracy) x image length.
    sigma_px: sub-pixel sd per endpoint coordinate, broadcastable to (N, k), for the
    subpixel / edge noise models (the edge model's per-setting bound); default the model's.
    Returns :class:`EntityErrors`.
    """
    if sigma_px is not None and noise.model == "pixel":
        raise ValueError("sigma_px: only for the subpixel and edge measurement-noise models")
    if model == "default":
        from planner.error_model.default import default_model
        return default_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, sigma_px=sigma_px, **kw)
    if model == "paper":
        return paper_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, sigma_px=sigma_px)
    if model == "montecarlo":
        return montecarlo_model(cam_T_world, A, B, camera, pose_error, noise, accuracy, rng=rng,
                                sigma_px=sigma_px, **kw)
    raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
