"""The genetic algorithm of seed 001 sec. 4.1, as the paper describes it.

- A chromosome is a sensor setting: six genes (tx, ty, tz, phi, theta, psi) of M
  bits each, plain binary, decoded linearly onto the problem's bounds.
- Initial population: N random chromosomes. The paper computes their fitness
  and lets selection work; offspring violating the constraints are eliminated,
  so here the initial population is drawn the same way (random chromosomes,
  those violating the constraints discarded and redrawn) until N are feasible
  (or ``init_max_draws`` is exhausted).
- Fitness of chromosome i, eqs. (21)-(22): P_i = sum_j P(|eps_j| <= L_j (1 - A)).
- Reproduction: N spins of a roulette wheel with slots proportional to P_i.
- Crossover: each chromosome is selected with probability Pc; selected ones are
  paired in order; each pair swaps the bits after one crossing point Y drawn
  uniformly among the 6M - 1 interior positions (the paper writes "between 0 and
  M - 1" with M the chromosome length); an offspring violating the constraints
  is eliminated.
- Mutation: every bit of every chromosome flips with probability Pm; a mutated
  chromosome violating the constraints is eliminated.
- Convergence: the total fitness of the population (taken after reproduction,
  when it has N members) changes by less than delta for ``patience``
  consecutive generations; ``max_generations`` caps the run.

Reporting (not part of the dynamics): the result is the fittest feasible
chromosome seen in any generation.

Where the paper leaves a choice open, :data:`VARIANTS` names the alternatives and
``optimize_ga``'s keyword arguments choose them (the defaults are the readings above);
benchmarks/ga_table3.py runs Table III with each (docs/planning.md):

- ``init``: ``feasible`` (redrawn until feasible) or ``random`` (N random chromosomes as
  drawn, the infeasible ones with fitness 0: "Initially, N numbers of chromosomes are
  generated randomly");
- ``mutation``: ``bit`` (every bit flips with probability Pm, as written) or ``chromosome``
  (a chromosome is mutated with probability Pm, one random bit flipped: the paper's
  discussion speaks of "the percentage of mutated chromosomes");
- ``infeasible``: ``eliminate`` (an infeasible offspring dies, its parent was replaced) or
  ``revert`` (the parent stays in its place);
- ``stop``: ``change`` (|change of the total| < delta) or ``decrease`` (the total "decreases
  less than delta": a rise counts as calm too);
- ``result``: ``best_seen`` (the fittest feasible chromosome of the whole run) or ``final``
  (the fittest feasible chromosome of the final population; none: infeasible result).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from planner.optimize.threads import single_threaded

from planner.optimize.result import OptimizeResult
from planner.optimize.problem import Problem

# the open choices of seed 001 sec. 4.1 (module docstring); the first of each is the default
VARIANTS = {"init": ("feasible", "random"), "mutation": ("bit", "chromosome"),
            "infeasible": ("eliminate", "revert"), "stop": ("change", "decrease"),
            "result": ("best_seen", "final")}


def decode(bits: np.ndarray, lower: npt.ArrayLike, upper: npt.ArrayLike, m: int) -> np.ndarray:
    """Chromosomes (N, 6m) of 0/1 -> decision vectors (N, 6): gene k (big-endian, m bits)
    maps integer n in [0, 2^m - 1] to lower_k + n / (2^m - 1) (upper_k - lower_k)."""
    b = np.asarray(bits, np.int64).reshape(-1, 6, m)
    weights = 1 << np.arange(m - 1, -1, -1, dtype=np.int64)
    n = b @ weights
    lo = np.asarray(lower, float)
    hi = np.asarray(upper, float)
    X: np.ndarray = lo + n / float((1 << m) - 1) * (hi - lo)
    return X


def encode(X: np.ndarray, lower: npt.ArrayLike, upper: npt.ArrayLike, m: int) -> np.ndarray:
    """Decision vectors (N, 6) -> nearest chromosomes (N, 6m)."""
    X = np.atleast_2d(np.asarray(X, float))
    lo = np.asarray(lower, float)
    hi = np.asarray(upper, float)
    n = np.rint(np.clip((X - lo) / (hi - lo), 0, 1) * ((1 << m) - 1)).astype(np.int64)
    shifts = np.arange(m - 1, -1, -1, dtype=np.int64)
    bits: np.ndarray = ((n[..., None] >> shifts) & 1).reshape(X.shape[0], 6 * m).astype(np.uint8)
    return bits


@single_threaded
def optimize_ga(problem: Problem, rng: np.random.Generator, *, pc: float = 0.9, pm: float = 0.1,
                population: int = 100, bits: int = 12, delta: float | None = None, patience: int = 5,
                max_generations: int = 1000, init_max_draws: int | None = None,
                feasibility_tol: float = 0.0, init: str = "feasible", mutation: str = "bit",
                infeasible: str = "eliminate", stop: str = "change", result: str = "best_seen",
                constraints_first: bool = False) -> OptimizeResult:
    """Seed 001's GA over ``problem`` (fitness: ``problem.fitness``, eq. 22).

    init, mutation, infeasible, stop, result: the paper's open choices (module docstring,
    :data:`VARIANTS`). constraints_first: check the constraints alone (the problem's
    ``info['margins']``) and evaluate the error model only on the chromosomes that satisfy
    them (same dynamics and result, fewer model evaluations; off by default, so the GA timed
    in benchmarks/optimizers.py is the one its figures were taken with).

    rng: numpy Generator (all randomness). delta: convergence threshold on the
    population's total fitness (default 1e-3 of its largest possible change,
    ``1e-3 * population * problem.info.get('fitness_max', 1)``).
    Returns an OptimizeResult whose ``history`` holds per generation
    (total fitness, best fitness, population after elimination).
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    for name, v in (("pc", pc), ("pm", pm)):
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{name} must be in [0, 1], got {v}")
    if population < 2 or bits < 1 or patience < 1:
        raise ValueError("population >= 2, bits >= 1 and patience >= 1 are required")
    for key, choice in (("init", init), ("mutation", mutation), ("infeasible", infeasible), ("stop", stop),
                        ("result", result)):
        if choice not in VARIANTS[key]:
            raise ValueError(f"{key} must be one of {', '.join(VARIANTS[key])}, got {choice!r}")
    t0 = time.perf_counter()
    ev0 = problem.evaluations
    n_pop, m = int(population), int(bits)
    length = 6 * m
    if delta is None:
        delta = 1e-3 * n_pop * float(problem.info.get("fitness_max", 1.0))
    if init_max_draws is None:
        init_max_draws = 1000 * n_pop

    assess = _Assessor(problem, m, feasibility_tol, constraints_first)
    if init == "random":
        pop = rng.integers(0, 2, size=(n_pop, length), dtype=np.uint8)
        fit, draws = assess(pop)[1], n_pop
    else:
        pop, fit, draws = _initial_population(rng, assess, n_pop, length, init_max_draws)
    history: list[tuple[float, float, int]] = []
    if pop.shape[0] == 0:
        return _result(problem, None, m, "no feasible chromosome in the initial draws "
                       f"({draws} random settings all violate a constraint)", False, 0, history, t0, ev0)
    msg = ""
    if pop.shape[0] < n_pop:
        msg = f"initial population has only {pop.shape[0]} feasible of {n_pop} after {draws} draws; "

    ops = _Operators(pc, pm, length, infeasible == "revert", mutation == "chromosome", stop == "decrease")
    pop, fit, gen, converged, msg = _evolve(rng, assess, ops, pop, fit, n_pop, delta, patience,
                                            max_generations, history, msg)
    final_bits = pop[int(np.argmax(fit))] if fit.size and fit.max() > 0 else None
    other = assess.best_bits if result == "final" else final_bits
    if result == "final":
        msg += "; result: the fittest of the final population"
    r = _result(problem, final_bits if result == "final" else assess.best_bits, m, msg, converged, gen, history,
                t0, ev0)
    # the other reading's answer of the same run (same dynamics): x, or None when it has none
    r.extra["best_seen_x" if result == "final" else "final_x"] = (
        None if other is None else decode(other[None, :], problem.lower, problem.upper, m)[0])
    return r


@dataclass(frozen=True)
class _Operators:
    """The generation's operators: rates, chromosome length and the variant flags."""
    pc: float
    pm: float
    length: int
    revert: bool
    per_chromosome: bool
    signed_stop: bool


def _evolve(rng: np.random.Generator, assess: _Assessor, ops: _Operators, pop: np.ndarray, fit: np.ndarray,
            n_pop: int, delta: float, patience: int, max_generations: int,
            history: list[tuple[float, float, int]], msg: str) -> tuple[np.ndarray, np.ndarray, int, bool, str]:
    """The generations: reproduction, the convergence test, crossover, mutation.
    -> (final population, its fitness, generations, converged, message)."""
    prev_total: float | None = None
    calm, converged, gen = 0, False, 0
    for gen in range(1, max_generations + 1):
        # ---- reproduction: N spins of the roulette wheel
        total_pool = fit.sum()
        p = fit / total_pool if total_pool > 0 else np.full(fit.size, 1.0 / fit.size)
        idx = rng.choice(fit.size, size=n_pop, p=p)
        pop, fit = pop[idx], fit[idx]
        total = float(fit.sum())
        # ---- convergence on the population's total fitness (signed: a rise is calm too)
        if prev_total is not None:
            change = prev_total - total if ops.signed_stop else abs(total - prev_total)
            calm = calm + 1 if change < delta else 0
        prev_total = total
        if calm >= patience:
            history.append((total, assess.best_fit, n_pop))
            converged = True
            break
        survivors, surv_fit = _crossover(rng, pop, fit, ops.pc, ops.length, assess, ops.revert)
        survivors, surv_fit = _mutate(rng, survivors, surv_fit, ops.pm, assess, ops.revert, ops.per_chromosome)
        history.append((total, assess.best_fit, int(survivors.shape[0])))
        if survivors.shape[0] == 0:
            msg += f"generation {gen}: every chromosome was eliminated; kept the previous population; "
            continue
        pop, fit = survivors, surv_fit
    if converged:
        msg += f"converged: total fitness changed < {delta:g} for {patience} generations"
    else:
        msg += f"stopped at max_generations={max_generations} without convergence"
    return pop, fit, gen, converged, msg


class _Assessor:
    """Decode and evaluate chromosomes: feasible ones keep their fitness (eq. 22, floored at
    0), violators get 0; remembers the best feasible chromosome seen."""

    def __init__(self, problem: Problem, m: int, feasibility_tol: float, constraints_first: bool = False):
        self.problem, self.m, self.tol = problem, m, feasibility_tol
        self.margins = problem.info.get("margins") if constraints_first else None
        self.best_fit: float = -np.inf
        self.best_bits: np.ndarray | None = None

    def __call__(self, chrom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        problem = self.problem
        X = decode(chrom, problem.lower, problem.upper, self.m)
        if self.margins is not None:         # the constraints alone first; the model on the feasible
            ok = np.all(np.asarray(self.margins(X)) <= self.tol, axis=1)
            fit = np.zeros(X.shape[0])
            if ok.any():
                fit[ok] = problem.evaluate_with_fitness(X[ok])[2]
        else:
            _, g, fit = problem.evaluate_with_fitness(X)
            ok = np.all(g <= self.tol, axis=1)
        ok &= np.isfinite(fit)
        fit = np.where(ok, np.maximum(fit, 0.0), 0.0)
        if ok.any():
            i = int(np.argmax(np.where(ok, fit, -np.inf)))
            if fit[i] > self.best_fit:
                self.best_fit, self.best_bits = float(fit[i]), chrom[i].copy()
        return ok, fit


def _initial_population(rng: np.random.Generator, assess: _Assessor, n_pop: int, length: int,
                        init_max_draws: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Random chromosomes, constraint violators redrawn (up to ``init_max_draws`` draws)."""
    pop = np.empty((0, length), np.uint8)
    fit = np.empty(0)
    draws = 0
    while pop.shape[0] < n_pop and draws < init_max_draws:
        batch = min(max(n_pop, 256), init_max_draws - draws)
        cand = rng.integers(0, 2, size=(batch, length), dtype=np.uint8)
        draws += batch
        ok, f = assess(cand)
        pop = np.concatenate([pop, cand[ok]])[:n_pop]
        fit = np.concatenate([fit, f[ok]])[:n_pop]
    return pop, fit, draws


def _crossover(rng: np.random.Generator, pop: np.ndarray, fit: np.ndarray, pc: float, length: int,
               assess: _Assessor, revert: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One-point crossover of pairs drawn with probability pc; parents are replaced by their
    feasible offspring (infeasible offspring are eliminated, or with ``revert`` replaced by
    their parent: offspring a's parent is a, b's is b)."""
    n_pop = pop.shape[0]
    keep = np.ones(n_pop, bool)
    sel = np.flatnonzero(rng.random(n_pop) < pc)
    sel = sel[: sel.size - sel.size % 2]
    new_bits: list[np.ndarray] = []
    new_fit: list[np.ndarray] = []
    if sel.size:
        a, b = sel[0::2], sel[1::2]
        y = rng.integers(1, length, size=a.size)
        mask = np.arange(length)[None, :] >= y[:, None]
        ca = np.where(mask, pop[b], pop[a])
        cb = np.where(mask, pop[a], pop[b])
        kids = np.concatenate([ca, cb])
        ok, f = assess(kids)
        keep[sel] = False                      # parents are replaced by their offspring
        if revert:
            parents = np.r_[a, b]
            kids[~ok], f[~ok] = pop[parents[~ok]], fit[parents[~ok]]
            ok = np.ones_like(ok)
        new_bits.append(kids[ok])
        new_fit.append(f[ok])
    return np.concatenate([pop[keep]] + new_bits), np.concatenate([fit[keep]] + new_fit)


def _mutate(rng: np.random.Generator, survivors: np.ndarray, surv_fit: np.ndarray, pm: float,
            assess: _Assessor, revert: bool = False, per_chromosome: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Bit-by-bit mutation with probability pm (or, ``per_chromosome``, one random bit of a
    chromosome drawn with probability pm); infeasible mutants are eliminated (``revert``: the
    chromosome stays as it was)."""
    if per_chromosome:
        flips = np.zeros(survivors.shape, bool)
        rows = np.flatnonzero(rng.random(survivors.shape[0]) < pm)
        flips[rows, rng.integers(0, survivors.shape[1], size=rows.size)] = True
    else:
        flips = rng.random(survivors.shape) < pm
    hit = flips.any(axis=1)
    if hit.any():
        mutants = survivors[hit] ^ flips[hit].astype(np.uint8)
        ok, f = assess(mutants)
        stay = np.logical_not(hit)
        if revert:                               # a failed mutant's original stays
            failed = np.zeros(hit.shape, bool)
            failed[np.flatnonzero(hit)[~ok]] = True
            stay = np.logical_or(stay, failed)
        survivors = np.concatenate([survivors[stay], mutants[ok]])
        surv_fit = np.concatenate([surv_fit[stay], f[ok]])
    return survivors, surv_fit


def _result(problem: Problem, best_bits: np.ndarray | None, m: int, msg: str, converged: bool, gens: int,
            history: list[tuple[float, float, int]], t0: float, ev0: int) -> OptimizeResult:
    if best_bits is None:
        x = 0.5 * (problem.lower + problem.upper)
    else:
        x = decode(best_bits[None, :], problem.lower, problem.upper, m)[0]
    f, g = problem.evaluate(x[None, :])
    feasible = best_bits is not None and bool(np.all(g[0] <= 0.0))
    best_fit = max((h[1] for h in history), default=float("nan"))
    return OptimizeResult(x=x, objective=float(f[0]), margins=g[0], success=converged and feasible,
                          feasible=feasible, message=msg, evaluations=problem.evaluations - ev0,
                          iterations=gens, time_s=time.perf_counter() - t0, method="ga",
                          history=history, extra={"best_fitness": best_fit})
