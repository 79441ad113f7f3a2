"""Coverage: candidate sensor settings, the fewest settings measuring every entity, and
their order.

1. Candidates: camera poses on viewing spheres around aim points (the part, each
   entity, groups of entities), several radii and rolls, plus the optimizers'
   results (:func:`viewing_sphere_candidates`).
2. For each candidate the set of entities it measures at or above the threshold
   (computed by the caller's assessor: constraints hold and P >= threshold).
3. The fewest candidates covering all entities: a 0/1 set-cover program solved
   exactly with ``scipy.optimize.milp`` (HiGHS); among all covers of that size the
   one whose worst entity probability (each entity taken from its best chosen
   setting) is highest, by a second MILP with the size fixed
   (:func:`minimum_cover`).
4. Order: a closed tour from and back to the home pose, nearest neighbour then
   2-opt, on a travel-cost matrix (:func:`tour`).
"""
from __future__ import annotations

import numpy as np

from planner.assessment import (FORM_BAND_P, NE, PER_ENTITY, PER_POSE, SIGMA_CAP_PX, Assessment, assess,
                                binding_constraint, covered_sets, edge_sigma, planned_entities)
from planner.capability_record import capability_of, model_record
from planner.corner_choice import corner_choice
from planner.geometry import cam_T_world_look_at, fibonacci_sphere, rz, transform
from planner.optimize.run import run_optimizer
from planner.optimize.threads import single_threaded
from planner.set_cover import Cover, brute_force_cover, minimum_cover, objective_cost
from planner.tour import home_joints, joint_travel_cost, nearest_joints, tour, tour_length

# the names planner.coverage has always offered (each defined in the module named above)
__all__ = ["NE", "PER_ENTITY", "PER_POSE", "SAMPLE_SPACING_MM", "SIGMA_CAP_PX", "Assessment", "Cover",
           "assess", "binding_constraint", "brute_force_cover", "capability_of", "clearance_cell",
           "covered_sets", "edge_sigma", "home_joints", "joint_travel_cost", "minimum_cover",
           "nearest_joints", "plan_recipe", "planned_entities", "set_lens_command", "tour", "tour_length",
           "viewing_sphere_candidates"]


# ------------------------------------------------------------------ candidates


def viewing_sphere_candidates(targets, radii, n_directions: int = 200, rolls=(0.0, np.pi / 2),
                              up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Look-at camera poses cam_T_world around aim points.

    targets (t, 3) aim points; radii (r,) distances (mm); directions from a Fibonacci
    sphere; each pose rolled about its optical axis by each of ``rolls`` (rad).
    -> (t * r * n_directions * len(rolls), 4, 4).
    """
    targets = np.atleast_2d(np.asarray(targets, float))
    radii = np.atleast_1d(np.asarray(radii, float))
    dirs = fibonacci_sphere(n_directions)
    eye = targets[:, None, None, :] + radii[None, :, None, None] * dirs[None, None, :, :]
    tgt = np.broadcast_to(targets[:, None, None, :], eye.shape)
    T = cam_T_world_look_at(eye.reshape(-1, 3), tgt.reshape(-1, 3), up)
    out = []
    for roll in rolls:
        out.append(transform(rz(roll), np.zeros(3)) @ T)
    return np.concatenate(out)



SAMPLE_SPACING_MM = 10.0     # part surface samples for the camera-body clearance


def clearance_cell(cell):
    """``cell`` (planner.kinematics.Cell) with its required clearance raised by half the
    surface-sample spacing: the samples can miss the true nearest point by up to that."""
    import dataclasses
    return dataclasses.replace(cell, clearance_mm=cell.clearance_mm + 0.5 * SAMPLE_SPACING_MM)



def set_lens_command(st, op, lens_tables, cam) -> None:
    """Give a planned setting its lens commands from the cell's tables for the optics ``op``
    (planner.optics.solve_optics); raises planner.lens_calibration.LensRangeError when the
    lens cannot be set so."""
    from planner.lens_calibration import lens_command
    cmd = lens_command(lens_tables["focus"], lens_tables["aperture"], float(op.d_optimal_mm[0]),
                       float(op.a_max_mm[0]), cam.focal_length_mm, cam.c, f_number=cam.f_number)
    st.focus_counts, st.aperture_step = int(cmd.focus_counts), int(cmd.aperture_setting)
    st.focus_distance_mm, st.image_distance_mm, st.f_number = (cmd.focus_distance_mm,
                                                               cmd.image_distance_mm, cmd.f_number)



@single_threaded
def plan_recipe(recipe, *, cell=None, optimizer: str = "default", seed: int | None = None,
                progress=None, n_directions: int = 48, groups: str = "auto", ga_options=None,
                lens_tables: dict | None = None, camera_calibration=None, part_form: bool = False,
                corner_correction: bool = True):
    """Plan a recipe: candidates, minimal cover, tour -> :class:`planner.plan.Plan`.

    cell: planner.kinematics.Cell (reachability, clearance, flange poses, tour from home)
    or None. optimizer: default | nlp | ga | de, run for the whole set, each entity and
    (groups "auto", k <= 5) each pair; its results join the viewing-sphere candidates.
    groups "aspect": instead of the pairs, the candidate groups of the part's entity-based
    aspect graph (seed 001 sec. 3.4; the maximal sets of entities visible together from
    one viewing domain), each optimized and sampled on its own viewing sphere; "none": the
    set and the single entities only.
    progress: callable(fraction, text). Deterministic for a seed (default: the recipe's).
    lens_tables: {"focus": [[counts, mm], ...], "aperture": [[step, f_number], ...]} (the cell's
    lens calibration): each setting gets its lens commands (planner.lens_calibration); a
    setting the lens cannot focus or stop down for makes its entities unmeasured (binding
    "lens"). With them and the recipe's ``planner.stop_down`` the camera gets the lens's stops
    (planner.camera.with_lens_stops): focus is held by stopping down from the recipe's f-number
    where the depth range needs it (planner.optics.lens_stop), and the setting's budget and
    exposure are taken at that stop.
    camera_calibration: the cell's calibration sd (a planner.calibration_term.CalibrationSd: the
    intrinsics', the hand-eye's and the fixture's, from controller/calibrate/budget.py): the
    planner keeps its nominal camera model; the sd enters the error budget's ``calibration``
    term only (planner/calibration_term.py).
    part_form: the form-aware cover (planner.assessment.covered_sets: a candidate must also meet
    the threshold with the budget's ``part_form`` term, docs/planning.md).
    corner_correction: a complete plan gets the shared-corner correction (planner/corner_plan.py
    correct_plan: each entity corrected from its neighbours' measured lengths, its part_form term
    the residual; docs/planning.md); False: the plan decides on the raw lengths.
    """
    from planner.plan import EntityRequirement, PlanBuilder as Plan

    say = progress or (lambda frac, text: None)
    if lens_tables is not None and recipe.planner.stop_down:   # may stop down to hold focus (planner/optics.py lens_stop)
        import dataclasses

        from planner.camera import with_lens_stops
        recipe = dataclasses.replace(recipe, camera=with_lens_stops(recipe.camera, lens_tables))
    seed = recipe.planner.seed if seed is None else int(seed)
    rng = np.random.default_rng(seed)
    thr = recipe.requirements.probability_threshold
    say(0.0, "loading the part")
    pm, vm, pts, cell = _part_models(recipe, cell, seed)
    if groups not in ("auto", "aspect", "none"):
        raise ValueError(f"groups must be auto, aspect or none, got {groups!r}")
    opt_T, opt_src, extra_groups = _optimizer_candidates(recipe, pm, groups, optimizer, rng, ga_options, say)
    say(0.6, "sampling the viewing sphere")
    sph = _sphere_candidates(recipe, extra_groups, n_directions)
    fid = np.zeros((0, 4, 4))
    if getattr(cell, "fiducials", None) is not None:     # entities framed with markers: planner/fiducial_candidates.py
        from planner.fiducial_candidates import fiducial_candidates
        fid = fiducial_candidates(recipe, cell.fiducials, pm, n_directions=n_directions)
    T_all = np.concatenate([np.array(opt_T).reshape(-1, 4, 4)] + sph + [fid])
    src = opt_src + ["sphere"] * (T_all.shape[0] - len(opt_src) - len(fid)) + ["fiducial"] * len(fid)
    say(0.7, f"assessing {T_all.shape[0]} candidate settings")
    asm = assess(T_all, recipe, visibility_model=vm, cell=cell, part_points=pts, threshold=thr,
                 lens_tables=lens_tables, part_form=part_form)
    covers, rows = focus_rescue(covered_sets(asm, T_all, recipe, thr), asm, thr)
    say(0.85, "choosing the fewest settings (MILP)")
    cover, settings, unmeasured, tour_cost, motion = corner_choice(     # planner/corner_choice.py
        covers, rows, asm, T_all, recipe, pm,
        lambda C: _choose(C, rows, asm, T_all, src, recipe, cell, pm, lens_tables, seed, say))
    say(0.95, "error budgets and coverage intervals")
    # with the corner correction, correct_plan computes the entities' rates (once, from the corrected split)
    capability = capability_of(settings, recipe, camera_calibration,
                               rates=not (corner_correction and not unmeasured and bool(settings)))
    model = model_record(recipe, optimizer, seed, groups, capability, T_all.shape[0], cover.optimal)
    if cover.record is not None:                 # how the image-referenced cover chose (planner/fiducial_assess.py)
        model["fiducial_cover"] = cover.record
    if getattr(getattr(cell, "fiducials", None), "digest", ""):   # the marker layout the plan holds for
        model["fiducials_digest"] = cell.fiducials.digest
    plan = Plan(recipe_name=recipe.name, recipe_digest=recipe.digest, settings=settings,
                entities=[EntityRequirement(e.name, e.nominal_mm, e.tolerance_mm, thr) for e in recipe.entities],
                unmeasured=unmeasured, model=model,
                tcp_T_cam=None if cell is None else cell.tcp_T_cam,
                base_T_part=None if cell is None else cell.base_T_part,
                home_base_T_tcp=None if cell is None else cell.home_base_T_tcp, tour_cost=tour_cost,
                motion=motion)
    if corner_correction and plan.complete:
        from planner.corner_plan import correct_plan
        correct_plan(plan, recipe, cover=part_form)
    say(1.0, "done")
    return plan


def focus_rescue(covers, asm, threshold):
    """covers with a row added for each entity that no candidate covers but that some candidate
    measures alone (constraints hold, P >= threshold) and covered_sets dropped there for the
    joint depth of field (it drops one of two entities at a tie): that candidate for it alone.
    -> (covers (n', k), the candidate of each row (n',)). Without such entities: unchanged."""
    C = np.asarray(covers, bool)
    rows = np.arange(C.shape[0])
    alone = asm.feasible & (asm.probability >= threshold)
    if asm.form_probability is not None:          # as covered_sets has it with the part_form term
        best = np.max(np.where(alone, asm.form_probability, -1.0), axis=0)
        alone &= asm.form_probability >= np.minimum(threshold, best - FORM_BAND_P)[None, :]
    lost = np.flatnonzero(~C.any(axis=0) & alone.any(axis=0))
    extra = [(int(i), int(j)) for j in lost for i in np.flatnonzero(alone[:, j])]
    if not extra:
        return C, rows
    add = np.zeros((len(extra), C.shape[1]), bool)
    add[np.arange(len(extra)), [j for _, j in extra]] = True
    return np.vstack([C, add]), np.r_[rows, [i for i, _ in extra]]


def _choose(C, rows, asm, T_all, src, recipe, cell, pm, lens_tables, seed, say):
    """The cover, its settings in tour order, the unmeasured entities, the tour's cost and (with
    the cell's collision model) the motion record: without a model the plain minimum cover;
    with one the arm-aware choice (planner/collision/choice.py). Rows of C are candidates
    ``rows[r]`` of asm / T_all. MotionRefused (a ValueError) naming the pairs."""
    P, cost = asm.probability[rows], objective_cost(recipe.planner.objective, asm)[rows]
    fid = getattr(cell, "fiducials", None)
    if fid is not None:      # image-referenced: stage 3 takes the PnP terms (planner/fiducial_assess.py pose_cost)
        from planner.fiducial_assess import cover_record, pnp_terms, pose_cost, pose_floor
        pnp, classic = pnp_terms(T_all, rows, C, recipe, asm.margins[:, :, :NE], fid), cost
        cost = pose_cost(pnp, recipe)
    model = None
    if cell is not None and getattr(cell, "collision", None) is not None:
        from planner.collision.plan_motion import model_for_cell
        model = model_for_cell(cell, None if pm is None else pm.mesh)
    if model is None:
        cover = minimum_cover(C, P, cost, floor=None if fid is None else pose_floor(recipe))
        if fid is not None:
            cover.record = cover_record(cover, minimum_cover(C, P, classic), pnp, P, recipe)
        unmeasured = _unmeasured(cover, asm, T_all, recipe)
        order, q0, tour_cost = _order(list(cover.chosen), rows, asm, T_all, cell)
        settings, _ = _settings(order, cover, rows, asm, T_all, src, q0, recipe, cell, pm, lens_tables, unmeasured)
        return cover, settings, unmeasured, tour_cost, None
    from planner.collision import choice
    from planner.collision.plan_motion import apply_motion
    screen = choice.ArmScreen(model, lambda r: cell.base_T_tcp_from_cam_T_part(T_all[rows[r]]))
    model.keep_memo = True           # the orders and covers tried share moves: each planned once
    qmap: dict = {}

    def first_order(chosen):
        order, q, tour_cost = _order(chosen, rows, asm, T_all, cell)
        qmap.clear()
        qmap.update(q)
        return order, tour_cost, joint_travel_cost(np.array([home_joints(cell)] + [q[r] for r in chosen]))

    def attempt(cover, order):
        unmeasured = _unmeasured(cover, asm, T_all, recipe, screen, C, P)
        settings, used = _settings(order, cover, rows, asm, T_all, src, qmap, recipe, cell, pm, lens_tables,
                                   unmeasured)
        if not settings:
            return settings, unmeasured, None
        say(0.93, "checking every setting and move for collisions")
        try:
            return settings, unmeasured, apply_motion(settings, cell, None, seed, model=model)
        except choice.MotionRefused as exc:      # the move named by rows, for the next order
            if exc.move is None:
                raise
            a, b = exc.move
            raise choice.MotionRefused(str(exc), move=(a if a == "home" else used[a], used[b])) from None

    got = choice.choose(C, P, cost, screen, first_order, attempt)
    settings, unmeasured, motion = got.result
    if motion is not None and (screen.refused or got.log):
        motion["view_choice"] = _choice_record(screen, got.log, rows)
    return got.cover, settings, unmeasured, got.tour_cost, motion


def _choice_record(screen, log, rows) -> dict:
    """The motion record's ``view_choice`` (only when the arm changed the choice): candidate
    settings checked and refused, and each cover refused for its moves (its candidates)."""
    return {"candidates_checked": int(screen.checked), "settings_refused": len(screen.refused),
            "covers_refused": [{"candidates": [int(rows[r]) for r in c], "moves": list(dict.fromkeys(m))}
                               for c, m in log]}


def _unmeasured(cover, asm, T_all, recipe, screen=None, C=None, P=None) -> list:
    """The entities the cover leaves unmeasured, with the binding constraint (``collision``
    where the arm check (``screen``) refused every candidate row of C measuring it)."""
    from planner.collision.choice import collision_reason
    from planner.plan import UnmeasuredEntity
    names = [e.name for e in recipe.entities]
    thr = recipe.requirements.probability_threshold
    out = []
    for j in cover.uncovered:
        why = None if screen is None else collision_reason(screen, C, P, int(j))
        if why is not None:
            out.append(UnmeasuredEntity(names[j], float(np.max(P[C[:, j], j])), "collision", why))
            continue
        b, p, why = binding_constraint(asm, int(j), thr)
        out.append(UnmeasuredEntity(names[j], p, b, why, **_best_u95(asm, T_all, recipe, int(j), b)))
    return out


def _part_models(recipe, cell, seed):
    """The part mesh (planner.mesh.PartMesh or None), its visibility model, the surface
    samples for the camera-body clearance (with a cell) and the cell with its clearance
    raised for them (:func:`clearance_cell`). -> (mesh, visibility model, samples, cell)."""
    from planner import kinematics
    from planner import mesh as meshmod

    A, B = recipe.endpoints
    pm = meshmod.mesh_from_recipe(recipe)
    vm = None
    if pm is not None:
        from planner.visibility import VisibilityModel
        vm = VisibilityModel(pm, A, B, [e.name for e in recipe.entities])
    pts = None
    if cell is not None and pm is not None:
        V, F = pm.mesh.vertices, pm.mesh.faces
        pts = kinematics.surface_samples(V, F, spacing_mm=SAMPLE_SPACING_MM, seed=seed)
        cell = clearance_cell(cell)
    return pm, vm, pts, cell


def _optimizer_candidates(recipe, pm, groups: str, optimizer: str, rng, ga_options, say):
    """The optimizer's pose for the whole set, each entity and (groups "auto", 2 < k <= 5) each
    pair, or (groups "aspect") each candidate group of the part's aspect graph.
    -> (poses cam_T_part, their sources "method:entities", the aspect groups)."""
    from planner.optimize.problem import problem_from_recipe

    names = [e.name for e in recipe.entities]
    k = len(names)
    subsets = [list(range(k))] + ([[j] for j in range(k)] if k > 1 else [])
    extra_groups: list[list[int]] = []
    if groups == "auto" and 2 < k <= 5:
        subsets += [[i, j] for i in range(k) for j in range(i + 1, k)]
    elif groups == "aspect":
        if pm is None:
            raise ValueError("groups 'aspect' needs the part mesh (the recipe's part.mesh)")
        from planner.aspect_graph import aspect_graph_from_recipe, candidate_groups
        say(0.02, "building the aspect graph")
        graph = aspect_graph_from_recipe(recipe, part=pm)
        for grp in candidate_groups(graph):
            idx = sorted(names.index(n) for n in grp)
            if 1 < len(idx) < k and idx not in extra_groups:
                extra_groups.append(idx)
        subsets += extra_groups
    opt_T, opt_src = [], []
    for n, sub in enumerate(subsets):
        say(0.05 + 0.55 * n / len(subsets), f"optimizing {'+'.join(names[j] for j in sub)}")
        prob = problem_from_recipe(recipe, entities=sub)
        res = run_optimizer(prob, optimizer, rng, ga_options=ga_options)
        assert prob.cam_T_world_fn is not None          # problem_from_recipe sets it
        opt_T.append(prob.cam_T_world_fn(res.x[None])[0])
        opt_src.append(f"{res.method}:{'+'.join(names[j] for j in sub)}")
    return opt_T, opt_src, extra_groups


def _sphere_candidates(recipe, extra_groups, n_directions: int) -> list:
    """Viewing-sphere candidates around the set, each entity and each aspect group, at
    distances from the one where the entities fill 90 % of the sensor to the resolution
    limit (a geometric ladder of 7). -> list of (n, 4, 4) cam_T_part."""
    from planner.constraints import min_image_length_mm
    from planner.optimize.default import aimed_starts

    A, B = recipe.endpoints
    cam = recipe.camera
    k = A.shape[0]
    dmax = cam.d * recipe.requirements.min_feature_mm / min_image_length_mm(cam, recipe.requirements.min_image_length_mm)
    sph = []
    for sub in [list(range(k))] + [[j] for j in range(k)] + extra_groups:
        P_ = np.concatenate([A[sub], B[sub]])
        rho = float(np.max(np.linalg.norm(P_ - P_.mean(axis=0), axis=1)))
        d_lo = max(rho * cam.d / (0.9 * float(min(cam.half_extent_mm))), 2 * cam.focal_length_mm + rho)
        T, _, _ = aimed_starts(A[sub], B[sub], cam, n_directions=n_directions, rolls=(0.0, np.pi / 2),
                               distances=np.geomspace(d_lo, max(dmax, 1.01 * d_lo), 7))
        sph.append(T)
    return sph


def _order(chosen: list, rows, asm, T_all, cell):
    """The chosen rows (candidates ``rows[r]``) in tour order: in joint space from and back to
    the home pose when every one has an IK solution (each taken nearest the home joints), else
    by camera position. -> (order, joints per chosen row, the tour's cost or None)."""
    from planner.geometry import invert as _inv

    home_q = home_joints(cell) if cell is not None else None
    qs = []
    for i in chosen:
        sols = asm.joints[rows[i]]
        if sols is not None and len(sols):
            qs.append(nearest_joints(sols, home_q if home_q is not None else np.zeros(6)))
        else:
            qs.append(None)
    if chosen and all(q is not None for q in qs) and home_q is not None:
        Q = np.array([home_q] + qs)
        D = joint_travel_cost(Q)
        order = [chosen[i - 1] for i in tour(D, 0)[1:]]
        qmap = dict(zip(chosen, qs))
        tour_cost: float | None = tour_length(D, tour(D, 0))
    else:
        pos = np.array([_inv(T_all[rows[i]])[:3, 3] for i in chosen]).reshape(-1, 3)
        D = np.linalg.norm(pos[:, None] - pos[None], axis=-1) if chosen else np.zeros((0, 0))
        o: np.ndarray | list[int] = tour(D, 0) if chosen else []
        order = [chosen[i] for i in o]
        qmap = dict(zip(chosen, qs))
        tour_cost = tour_length(D, o) if chosen else None
    return order, qmap, tour_cost


def _settings(order, cover, rows, asm, T_all, src, qmap, recipe, cell, pm, lens_tables, unmeasured):
    """The plan's settings in tour order: each chosen row's entities, optics and (with the
    cell's lens tables) lens commands; row r is candidate ``rows[r]``. An entity the edge model
    at the setting's own optics, or a lens that cannot be set, leaves unmeasured is appended to
    ``unmeasured``. -> (settings, the row of each)."""
    from planner import optics
    from planner.exposure import setting_exposure_scale
    from planner.plan import PlannedSetting, UnmeasuredEntity

    A, B = recipe.endpoints
    names = [e.name for e in recipe.entities]
    k = len(names)
    thr = recipe.requirements.probability_threshold
    cam = recipe.camera
    settings: list[PlannedSetting] = []
    used: list[int] = []
    for n, r in enumerate(order):
        ents = [j for j in range(k) if cover.assignment[j] == r]
        i = int(rows[r])
        S = np.array(ents)
        op = optics.solve_optics(T_all[i], A[S], B[S], cam)
        pe = planned_entities(asm, i, ents, A, B, names)
        xs = setting_exposure_scale(T_all[i], recipe, pm, float(op.f_number[0]))
        if recipe.planner.measurement_noise.model == "edge":
            pe, short = _edge_at_setting(T_all[i], ents, pe, op, recipe, pm, thr, xs)
            for e in short:
                unmeasured.append(UnmeasuredEntity(
                    e.name, e.probability, "localisation",
                    f"at the setting's focus and f/{float(op.f_number[0]):.3g} the edge localisation "
                    f"({e.sigma_px:.3f} px) leaves P = {e.probability:.4f} below the threshold {thr}"))
            if not pe:
                continue
        st = PlannedSetting(
            index=n, cam_T_part=T_all[i], entities=pe, focus_distance_mm=float(op.focus_distance_mm[0]),
            image_distance_mm=float(op.d_optimal_mm[0]), f_number=float(op.f_number[0]),
            base_T_tcp=None if cell is None else cell.base_T_tcp_from_cam_T_part(T_all[i]),
            joints_rad=qmap.get(r), source=src[i])
        if xs is not None:                       # the exposure for these edges (planner/exposure.py)
            st.exposure_scale, st.exposure_f_number = xs, float(op.f_number[0])
        if lens_tables is not None:
            from planner.lens_calibration import LensRangeError
            try:
                set_lens_command(st, op, lens_tables, cam)
            except LensRangeError as exc:
                for e in pe:
                    unmeasured.append(UnmeasuredEntity(e.name, e.probability, "lens",
                                                       f"the lens cannot be set for its best setting: {exc}"))
                continue
        st.index = len(settings)
        settings.append(st)
        used.append(int(r))
    return settings, used


def _best_u95(asm, T_all, recipe, j: int, binding: str) -> dict:
    """For an entity no setting measures at the threshold because of its probability: the
    coverage half-width U95 (object mm) at the constraint-satisfying candidate with the best P,
    and the requirement it misses (the exit-3 report names both)."""
    from planner.capability import coverage_halfwidth
    feas = asm.feasible[:, j]
    if binding != "probability" or not feas.any():
        return {}
    i = int(np.flatnonzero(feas)[np.argmax(asm.probability[feas, j])])
    u = coverage_halfwidth(T_all[i], recipe, j, 0.95)
    E = asm.errors
    L_img = float(E.image_length_mm[i, j])
    opi = recipe.entities[j].length_mm / L_img if L_img > 0 else float("nan")
    return {"best_u95_mm": u if np.isfinite(u) else None,
            "requirement_mm": float(E.dL_mm[i, j] * opi)}


def _edge_at_setting(T, ents, pe, op, recipe, part, thr, exposure_scale=None):
    """The edge model at the chosen setting's optics (its focus and f-number, not the
    candidate's conservative blur): each entity's sd, P, mean and sd re-evaluated. -> (kept,
    entities whose P fell below the threshold)."""
    from planner.error_model import models as error_models
    A, B = recipe.endpoints
    sig = edge_sigma(T[None], recipe, part, entities=ents, image_distance_mm=float(op.d_optimal_mm[0]),
                     f_number=float(op.f_number[0]), exposure_scale=exposure_scale)
    E = error_models.evaluate(T[None], A[ents], B[ents], recipe.camera, recipe.pose_error,
                              recipe.planner.measurement_noise, recipe.accuracy_for(ents), model=recipe.planner.model,
                              sigma_px=sig, **({"rng": recipe.planner.seed, "samples": 20_000}
                                               if recipe.planner.model == "montecarlo" else {}))
    kept: list = []
    short: list = []
    for n, e in enumerate(pe):
        mean, mse = float(E.mean_mm[0, n]), float(E.mse_mm2[0, n])
        e.probability = float(np.nan_to_num(E.probability[0, n]))
        e.mean_mm, e.mse_mm2 = mean, mse
        e.sd_mm = float(np.sqrt(max(mse - mean * mean, 0.0)))
        e.sigma_px = float(sig[0, n])
        (kept if e.probability >= thr else short).append(e)
    return kept, short
