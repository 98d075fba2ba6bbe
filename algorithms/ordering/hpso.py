"""Hybrid particle swarm optimisation (HPSO) of the viewpoint order, seed section 2.1.3.

The seed treats viewpoint sorting as an open travelling-salesman problem scored by eq. (1)
and solves it with a PSO whose velocity update is replaced by genetic operators, plus a
simulated-annealing acceptance:

1. each particle's current order is crossed with its personal best and then with the global
   best (order crossover, OX: a random slice of the best order is kept in place, the other
   positions are filled with the remaining viewpoints in the particle's own order);
2. the child is mutated with probability ``mutation_rate`` (inversion of a random slice, or a
   swap of two viewpoints);
3. the child replaces the particle's order by the Metropolis criterion: always when it is
   not worse, otherwise with probability exp(-Δ / T), so that a limited worsening is allowed;
   the temperature cools geometrically from ``t0`` to ``t0 * t_final_ratio`` over the run;
4. personal and global bests are updated; the global best after each iteration is the
   fitness curve (the seed's Fig. 6b).

One addition to the seed's description, on by default and switchable
(``seed_nearest_neighbour``): one particle of the initial swarm is the nearest-neighbour order
instead of a random permutation. On 79 random 6-D viewpoints with 1-4 candidates each,
1000-1500 iterations then land at 0.98-1.01 times the 2-opt cost, where a fully random swarm
is still 1-6 % above 2-opt after 5000 iterations. The seeded swarm can stay in the
nearest-neighbour basin, though: on one 79 x 8-candidate instance a random swarm ran for 3000
iterations ended 2.3 % below the seeded one. Pass ``False`` for the seed's random swarm.
For a final local polish, hand the result's order to
``baselines.two_opt(problem, initial_order=result.order)``, which never makes it worse.

The configuration choice (1..8 IK candidates per viewpoint) is not part of the particle: every
order is scored with its optimal configurations by the min-plus dynamic programme of
:meth:`OrderingProblem.batch_costs`, which is exact and vectorised over the swarm. All random
draws come from one ``numpy.random.Generator``; the same seed gives the same result.
"""

from __future__ import annotations

import time
from typing import Literal, get_args

import numpy as np

from algorithms.ordering.baselines import nearest_neighbour
from algorithms.ordering.cost import FloatArray, IntArray, OrderingProblem, OrderingResult

Mutation = Literal["inversion", "swap", "mixed"]
MUTATIONS: tuple[str, ...] = get_args(Mutation)


def _random_slices(rng: np.random.Generator, p: int, n: int) -> tuple[IntArray, IntArray]:
    """P random slices [lo, hi] (inclusive) of positions 0..n-1, each at least 1 long."""
    a = rng.integers(0, n, size=p)
    b = rng.integers(0, n, size=p)
    return np.minimum(a, b), np.maximum(a, b)


def order_crossover(rng: np.random.Generator, parents: IntArray, donors: IntArray) -> IntArray:
    """Vectorised order crossover (OX) of P permutation pairs (P, N) -> children (P, N).

    Child p keeps ``donors[p, lo:hi+1]`` in place and fills the other positions, left to right,
    with the viewpoints of ``parents[p]`` not in that slice, in ``parents[p]``'s order.
    """
    p, n = parents.shape
    lo, hi = _random_slices(rng, p, n)
    pos = np.arange(n)[None, :]
    in_slice = (pos >= lo[:, None]) & (pos <= hi[:, None])
    rows = np.repeat(np.arange(p), n).reshape(p, n)
    taken = np.zeros((p, n), dtype=bool)
    taken[rows[in_slice], donors[in_slice]] = True
    keep = ~np.take_along_axis(taken, parents, axis=1)
    child = np.where(in_slice, donors, 0)
    # Row-major boolean indexing fills each row's free positions with its kept genes in order;
    # both masks have n - (hi - lo + 1) entries per row.
    child[~in_slice] = parents[keep]
    return child


def mutate(rng: np.random.Generator, orders: IntArray, rate: float,
           kind: Mutation = "mixed") -> IntArray:
    """Mutate each row of ``orders`` (P, N) with probability ``rate``.

    ``"inversion"`` reverses a random slice (a 2-opt move), ``"swap"`` exchanges two
    viewpoints, ``"mixed"`` picks one of the two with equal probability per row.
    """
    p, n = orders.shape
    lo, hi = _random_slices(rng, p, n)
    hit = rng.random(p) < rate
    use_swap = {"inversion": np.zeros(p, dtype=bool), "swap": np.ones(p, dtype=bool),
                "mixed": rng.random(p) < 0.5}[kind]
    pos = np.arange(n)[None, :]
    inside = (pos >= lo[:, None]) & (pos <= hi[:, None])
    inv = np.where(inside, lo[:, None] + hi[:, None] - pos, pos)
    swp = np.where(pos == lo[:, None], hi[:, None], np.where(pos == hi[:, None], lo[:, None], pos))
    idx = np.where(use_swap[:, None], swp, inv)
    idx = np.where(hit[:, None], idx, pos)
    return np.take_along_axis(orders, idx, axis=1)


def _check(name: str, value: float, lo: float, hi: float, lo_open: bool = False,
           hi_open: bool = False) -> None:
    bad_lo = value <= lo if lo_open else value < lo
    bad_hi = value >= hi if hi_open else value > hi
    if not np.isfinite(value) or bad_lo or bad_hi:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ValueError(f"{name} = {value}; allowed: {lb}{lo}, {hi}{rb}")


def order_by_hpso(problem: OrderingProblem, *, rng: np.random.Generator | int,
                  iterations: int = 1000, n_particles: int = 48, mutation_rate: float = 0.9,
                  mutation: Mutation = "mixed", t0: float | None = None,
                  t_final_ratio: float = 1e-3, seed_nearest_neighbour: bool = True,
                  initial_orders: IntArray | None = None) -> OrderingResult:
    """Order the viewpoints of ``problem`` by HPSO (seed section 2.1.3, fitness eq. (1)).

    Parameters:
        rng: a ``numpy.random.Generator`` or an integer seed (same seed, same result).
        iterations: swarm iterations (the seed ran 5000; the scenario default is 300).
        n_particles: swarm size (>= 2).
        mutation_rate: probability in [0, 1] that a child is mutated.
        mutation: ``"inversion"``, ``"swap"`` or ``"mixed"``.
        t0: initial SA temperature [rad]; ``None`` sets it to the mean cost increase of
            random mutations of the initial swarm, so that a typical worsening is first
            accepted with probability 1/e.
        t_final_ratio: final temperature as a fraction of ``t0``, in (0, 1]; the
            temperature cools geometrically, T_k = t0 * t_final_ratio^(k / iterations).
        seed_nearest_neighbour: put the nearest-neighbour order
            (:func:`~algorithms.ordering.baselines.nearest_neighbour`) in the initial swarm;
            ``False`` gives the seed's all-random swarm.
        initial_orders: optional (P0, N) further permutations placed in the initial swarm;
            the remaining particles are random permutations.

    Returns an :class:`OrderingResult` with ``fitness_curve`` of length ``iterations + 1``:
    the global best cost [rad] of the initial swarm and after every iteration.
    """
    t_start = time.perf_counter()
    if iterations < 1:
        raise ValueError(f"iterations = {iterations}; allowed: >= 1")
    if n_particles < 2:
        raise ValueError(f"n_particles = {n_particles}; allowed: >= 2")
    _check("mutation_rate", mutation_rate, 0.0, 1.0)
    _check("t_final_ratio", t_final_ratio, 0.0, 1.0, lo_open=True)
    if mutation not in MUTATIONS:
        raise ValueError(f"mutation = {mutation!r}; allowed: {', '.join(MUTATIONS)}")
    if t0 is not None:
        _check("t0", t0, 0.0, np.inf, lo_open=True, hi_open=True)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    n = problem.n_viewpoints
    if n <= 2:
        # One or two viewpoints: compare the (at most two) orders exhaustively.
        cands = np.array([[0, 1], [1, 0]], dtype=np.intp) if n == 2 else np.zeros((1, 1),
                                                                                 np.intp)
        costs = problem.batch_costs(cands)
        best = cands[int(np.argmin(costs))]
        curve = np.full(iterations + 1, float(costs.min()))
        return problem.result(best, "hpso", fitness_curve=curve,
                              solve_time_s=time.perf_counter() - t_start)

    x = np.argsort(gen.random((n_particles, n)), axis=1).astype(np.intp)
    seeds: list[IntArray] = []
    if seed_nearest_neighbour:
        seeds.append(nearest_neighbour(problem).order)
    if initial_orders is not None:
        seeds.extend(problem.check_order(o) for o in np.atleast_2d(np.asarray(initial_orders)))
    if len(seeds) > n_particles:
        raise ValueError(f"{len(seeds)} initial orders for {n_particles} particles; allowed: "
                         f"at most n_particles")
    for r, o in enumerate(seeds):
        x[r] = o
    fx = problem.batch_costs(x)
    pbest, fp = x.copy(), fx.copy()
    g = int(np.argmin(fp))
    gbest, fg = pbest[g].copy(), float(fp[g])

    if t0 is None:
        probe = mutate(gen, x, 1.0, mutation)
        rise = problem.batch_costs(probe) - fx
        rise = rise[rise > 0]
        t0 = float(rise.mean()) if rise.size else max(fg, 1.0) * 1e-3
    alpha = t_final_ratio ** (1.0 / iterations)
    temp = t0

    curve: FloatArray = np.empty(iterations + 1)
    curve[0] = fg
    for it in range(iterations):
        child = order_crossover(gen, x, pbest)
        child = order_crossover(gen, child, np.broadcast_to(gbest, child.shape))
        child = mutate(gen, child, mutation_rate, mutation)
        fc = problem.batch_costs(child)
        delta = fc - fx
        accept = (delta <= 0) | (gen.random(n_particles) < np.exp(-np.maximum(delta, 0) / temp))
        x[accept] = child[accept]
        fx[accept] = fc[accept]
        better = fx < fp
        pbest[better] = x[better]
        fp[better] = fx[better]
        g = int(np.argmin(fp))
        if fp[g] < fg:
            gbest, fg = pbest[g].copy(), float(fp[g])
        curve[it + 1] = fg
        temp *= alpha
    return problem.result(gbest, "hpso", fitness_curve=curve,
                          solve_time_s=time.perf_counter() - t_start)
