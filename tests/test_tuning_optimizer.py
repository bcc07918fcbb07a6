"""The tuning driver: CMA-ES over a bounded, log-scaled space, seeded and resumable.

Sources: the issue "workbench tune", item 2 (a real optimiser, seeded and resumable: a crash
or Ctrl-C loses at most the running batch; candidates evaluated in parallel, locally or on a
Dask cluster); toy problems whose optimum is known in closed form; the module docstring of
workbench/tuning/optimizer.py for the mapping, the penalty and the files.
"""

from __future__ import annotations

import io
import json
import math
import pickle
import time

import numpy as np
import pytest

from workbench.errors import ConfigError
from workbench.tuning import (Candidate, Evaluation, Parameter, SearchSpace, dask_map, local_map,
                              penalised_objectives, tqdm_progress, tune)

WIDE = SearchSpace([Parameter("a", 1e-3, 1e3, 1.0), Parameter("b", 1e-3, 1e3, 1.0)])
BOX = SearchSpace([Parameter("a", 1e-2, 1e2, 5.0), Parameter("b", 1e-2, 1e2, 5.0)])


def bowl(c: Candidate) -> Evaluation:
    """Minimum 0 at a = 2.5, b = 0.1 exactly (in log10 a quadratic bowl)."""
    a, b = c.values
    return Evaluation(c, (math.log10(a) - math.log10(2.5)) ** 2 + 3 * (math.log10(b) + 1) ** 2)


def hyperbola(c: Candidate) -> Evaluation:
    """min a + b subject to a b >= 1: the optimum is a = b = 1, objective 2 (AM-GM). The
    objective is reported for infeasible candidates too (it is lower there), with info in
    numpy types and a non-finite number, as a simulation's would be."""
    a, b = c.values
    return Evaluation(c, a + b, feasible=bool(a * b >= 1), constraints={"ab>=1": 1 - a * b},
                      info={"ab": np.float64(a * b), "margin": np.array([a, b]), "peak": math.inf})


def batch_of(fn, calls=None):
    def evaluate_batch(cands):
        if calls is not None:
            calls.append(cands[0].generation)
        return [fn(c) for c in cands]
    return evaluate_batch


def square_after(x):
    """Module level, so spawned workers can import it; the later items finish first."""
    time.sleep(0.02 * (6 - x))
    return x * x


# ------------------------------------------------------------------------------ the space
def test_the_space_maps_log_and_linear_gains_onto_the_0_10_box():
    """Module docstring: log10(value) scaled so [lower, upper] -> [0, 10]; out-of-box internal
    points clip to the bounds; linear parameters map linearly."""
    sp = SearchSpace([Parameter("k", 1e-3, 1e3, 1.0), Parameter("c", -1.0, 3.0, 0.0, log=False)])
    assert sp.names == ("k", "c")
    np.testing.assert_allclose(sp.to_internal([1e-3, -1.0]), [0, 0], atol=1e-12)
    np.testing.assert_allclose(sp.to_internal([1e3, 3.0]), [10, 10], atol=1e-12)
    np.testing.assert_allclose(sp.to_internal([1.0, 0.0]), [5, 2.5], atol=1e-12)
    np.testing.assert_allclose(sp.to_internal([10.0, 1.0]), [5 + 10 / 6, 5], atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = np.array([10 ** rng.uniform(-3, 3), rng.uniform(-1, 3)])
        np.testing.assert_allclose(sp.to_values(sp.to_internal(v)), v, rtol=1e-12)
    np.testing.assert_array_equal(sp.to_values([-1.0, 11.0]), [1e-3, 3.0])  # clipped
    np.testing.assert_array_equal(sp.to_values([12.0, -0.5]), [1e3, -1.0])


@pytest.mark.parametrize("bad", [lambda: Parameter("k", 0.0, 1.0, 0.5),  # log needs lower > 0
                                 lambda: Parameter("k", 1.0, 2.0, 3.0),  # initial outside
                                 lambda: Parameter("k", 2.0, 1.0, 1.5),  # empty range
                                 lambda: SearchSpace([Parameter("k", 1, 2, 1), Parameter("k", 1, 2, 1)]),
                                 lambda: SearchSpace([])])
def test_a_bad_space_is_a_config_error(bad):
    """workbench.errors: a bad argument of a library call is a ConfigError."""
    with pytest.raises(ConfigError):
        bad()


# ------------------------------------------------------------------------------ toy optima
def test_finds_the_analytic_optimum_of_a_log_bowl(tmp_path):
    """f(a, b) = (log10 a - log10 2.5)^2 + 3 (log10 b + 1)^2 on [1e-3, 1e3]^2: a = 2.5, b = 0.1
    to 1e-3 relative within 600 evaluations (measured: ~4e-8 after ~440, CMA's tolfun)."""
    import cma  # not at module level: the spawned workers of the local_map test import this module

    res = tune(WIDE, batch_of(bowl), seed=3, budget=600, state_dir=tmp_path)
    np.testing.assert_allclose(res.best.values, [2.5, 0.1], rtol=1e-3)
    assert res.best_values == pytest.approx({"a": 2.5, "b": 0.1}, rel=1e-3)
    assert res.n_evaluations <= 600 + 5 and res.n_evaluations == len(res.evaluations)
    assert res.optimizer == "cma-es" and res.optimizer_version == cma.__version__ and res.seed == 3
    assert res.best_evaluation.objective == min(e.objective for e in res.evaluations)
    json.dumps(res.to_dict(), allow_nan=False)


def test_constrained_best_is_feasible_and_at_the_constrained_optimum(tmp_path):
    """min a + b s.t. a b >= 1: the best is feasible, a = b = 1 to 1 % (measured ~3e-4 at 600
    evaluations), although infeasible candidates with a lower objective were evaluated."""
    res = tune(BOX, batch_of(hyperbola), seed=0, budget=600, state_dir=tmp_path)
    assert res.best_evaluation.feasible and res.best.values.prod() >= 1
    np.testing.assert_allclose(res.best.values, [1.0, 1.0], rtol=1e-2)
    tempting = [e for e in res.evaluations if not e.feasible and e.objective < res.best_evaluation.objective]
    assert tempting, "the test needs infeasible candidates that beat the best on objective"
    assert res.best_evaluation.objective == min(e.objective for e in res.evaluations if e.feasible)
    so_far = [h["best_so_far"] for h in res.history]
    assert so_far == sorted(so_far, reverse=True) and so_far[-1] == res.best_evaluation.objective


def test_no_feasible_candidate_gives_no_best(tmp_path):
    """An infeasible candidate is never returned as best, even when all are infeasible."""
    res = tune(BOX, batch_of(lambda c: Evaluation(c, 0.0, feasible=False)), seed=1, budget=12, state_dir=tmp_path)
    assert res.best is None and res.best_evaluation is None and res.best_values is None
    assert all(h["best"] is None and h["n_feasible"] == 0 for h in res.history)


def test_cma_is_told_finite_penalties_ranked_behind_the_feasible(tmp_path, monkeypatch):
    """Module docstring: infeasible -> worst feasible + 1 + violation; never inf (nor NaN)."""
    import cma

    c = Candidate(0, 0, np.ones(2))
    evs = [Evaluation(c, 1.0), Evaluation(c, 3.0), Evaluation(c, -5.0, False, {"g": 0.5, "h": -2.0}),
           Evaluation(c, 0.0, False), Evaluation(c, math.inf, True), Evaluation(c, -1.0, False, {"g": 4.0})]
    assert penalised_objectives(evs) == [1.0, 3.0, 4.5, 4.0, 4.0, 8.0]
    assert penalised_objectives(evs[2:4], fallback=10.0) == [11.5, 11.0]
    told = []
    real_tell = cma.CMAEvolutionStrategy.tell
    monkeypatch.setattr(cma.CMAEvolutionStrategy, "tell",
                        lambda es, X, f, *a, **k: (told.extend(f), real_tell(es, X, f, *a, **k))[1])

    def mixed(cand):  # failures (NaN), infeasible with an infinite constraint, and feasible
        k = cand.index % 3
        return Evaluation(cand, [math.nan, 1.0, float(cand.values.sum())][k], feasible=k != 1,
                          constraints={"g": math.inf} if k == 1 else None)
    tune(BOX, batch_of(mixed), seed=2, budget=30, state_dir=tmp_path)
    assert len(told) >= 30 and all(math.isfinite(v) for v in told)


# ------------------------------------------------------------------------------ seeds
def test_same_seed_same_evaluations_other_seed_other(tmp_path):
    """Seeded: the same seed gives identical candidates, whatever the objective draws from
    numpy's global generator (CMA has its own); another seed gives others."""
    def noisy(c):
        np.random.seed(int(c.index))  # an objective that reseeds and draws the global generator
        np.random.rand(3)
        return bowl(c)
    one = tune(WIDE, batch_of(bowl), seed=7, budget=60, state_dir=tmp_path / "1")
    two = tune(WIDE, batch_of(noisy), seed=7, budget=60, state_dir=tmp_path / "2")
    other = tune(WIDE, batch_of(bowl), seed=8, budget=60, state_dir=tmp_path / "3")
    assert one.evaluations == two.evaluations and one.history == two.history
    assert not np.array_equal(one.evaluations[0].candidate.values, other.evaluations[0].candidate.values)
    with pytest.raises(ValueError):  # read-only: an objective cannot change the record
        one.evaluations[0].candidate.values[0] = 1.0


# ------------------------------------------------------------------------------ resume
@pytest.mark.parametrize("at", [3, 0])
def test_interrupted_then_resumed_equals_uninterrupted(tmp_path, at):
    """The issue: a Ctrl-C loses at most the running batch. KeyboardInterrupt from
    evaluate_batch at generation ``at``: generations before it are on disk; resume=True ends
    with the evaluations, history and result of an uninterrupted run (a torn last line of
    evaluations.jsonl, as a crash mid-append leaves, is dropped)."""
    whole = tune(BOX, batch_of(hyperbola), seed=5, budget=120, popsize=8, state_dir=tmp_path / "whole")

    def interrupted(cands):
        if cands[0].generation == at:
            raise KeyboardInterrupt
        return [hyperbola(c) for c in cands]
    d = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        tune(BOX, interrupted, seed=5, budget=120, popsize=8, state_dir=d)
    lines = (d / "evaluations.jsonl").read_text().splitlines()
    assert len(lines) == 8 * at
    if at:
        assert pickle.loads((d / "cma_state.pkl").read_bytes())["generation"] == at
        assert len(json.loads((d / "history.json").read_text())) == at
    with open(d / "evaluations.jsonl", "a") as f:
        f.write('{"generation": 3, "ind')
    calls = []
    resumed = tune(BOX, batch_of(hyperbola, calls), seed=5, budget=120, popsize=8, state_dir=d, resume=True)
    assert calls[0] == at
    assert resumed.evaluations == whole.evaluations and resumed.history == whole.history
    assert resumed.best == whole.best and resumed.best_evaluation == whole.best_evaluation
    assert resumed.to_dict() == whole.to_dict()
    assert (d / "evaluations.jsonl").read_text() == (tmp_path / "whole" / "evaluations.jsonl").read_text()


def test_state_dir_is_never_overwritten_nor_resumed_by_another_run(tmp_path):
    """A non-empty state_dir without resume, or a resume with another seed or space: a
    ConfigError naming what differs. A finished run resumed with the same arguments gives
    its result again without evaluating anything."""
    first = tune(WIDE, batch_of(bowl), seed=4, budget=24, state_dir=tmp_path)
    with pytest.raises(ConfigError, match="resume=True"):
        tune(WIDE, batch_of(bowl), seed=4, budget=24, state_dir=tmp_path)
    with pytest.raises(ConfigError, match="seed"):
        tune(WIDE, batch_of(bowl), seed=5, budget=24, state_dir=tmp_path, resume=True)
    narrow = SearchSpace([Parameter("a", 1e-2, 1e3, 1.0), Parameter("b", 1e-3, 1e3, 1.0)])
    with pytest.raises(ConfigError, match="space"):
        tune(narrow, batch_of(bowl), seed=4, budget=24, state_dir=tmp_path, resume=True)
    with pytest.raises(ConfigError, match="popsize"):
        tune(WIDE, batch_of(bowl), seed=4, budget=24, popsize=10, state_dir=tmp_path, resume=True)
    (tmp_path.parent / "other").mkdir()
    (tmp_path.parent / "other" / "notes.txt").write_text("x")
    with pytest.raises(ConfigError, match="not a tuning state"):
        tune(WIDE, batch_of(bowl), seed=4, budget=24, state_dir=tmp_path.parent / "other", resume=True)
    calls = []
    again = tune(WIDE, batch_of(bowl, calls), seed=4, budget=24, state_dir=tmp_path, resume=True)
    assert calls == [] and again.to_dict() == first.to_dict()


# ------------------------------------------------------------------------------ stopping
def test_budget_stop_callback_and_cma_termination(tmp_path):
    """Budget = evaluations, stopping at the first generation that reaches it; the stop
    callback; CMA's own termination (a flat objective)."""
    res = tune(WIDE, batch_of(bowl), seed=1, budget=25, popsize=6, state_dir=tmp_path / "b")
    assert (res.n_evaluations, res.n_generations, res.stop_reason) == (30, 5, "budget")
    res = tune(WIDE, batch_of(bowl), seed=1, budget=24, popsize=6, state_dir=tmp_path / "b24")
    assert (res.n_evaluations, res.n_generations) == (24, 4)  # reached exactly: no further generation
    seen = []
    res = tune(WIDE, batch_of(bowl), seed=1, budget=100, popsize=6, state_dir=tmp_path / "s",
               progress=lambda g, n, best: seen.append((g, n, best)), stop=lambda g, n, best: g >= 2)
    assert (res.n_generations, res.stop_reason) == (3, "stop callback")
    assert [s[:2] for s in seen] == [(0, 6), (1, 12), (2, 18)] and seen[-1][2] == res.best_objective
    res = tune(WIDE, batch_of(lambda c: Evaluation(c, 1.0)), seed=1, budget=10_000, state_dir=tmp_path / "f")
    assert res.stop_reason.startswith("cma: ") and res.n_evaluations < 10_000


def test_files_are_strict_json_with_the_documented_fields(tmp_path):
    """Module docstring: evaluations.jsonl and history.json, non-finite numbers as null."""
    tune(BOX, batch_of(hyperbola), seed=2, budget=16, popsize=8, state_dir=tmp_path)

    def strict(text):
        return json.loads(text, parse_constant=lambda s: pytest.fail(f"non-JSON constant {s}"))
    recs = [strict(s) for s in (tmp_path / "evaluations.jsonl").read_text().splitlines()]
    assert [r["index"] for r in recs] == list(range(16)) and [r["generation"] for r in recs] == [0] * 8 + [1] * 8
    assert set(recs[0]) == {"generation", "index", "values", "objective", "feasible", "constraints", "info"}
    assert set(recs[0]["values"]) == {"a", "b"} and recs[0]["info"]["peak"] is None
    hist = strict((tmp_path / "history.json").read_text())
    assert [h["n_evaluations"] for h in hist] == [8, 16]
    assert set(hist[0]) == {"generation", "n_evaluations", "n_feasible", "best", "median", "best_so_far", "sigma"}
    assert strict((tmp_path / "tune.json").read_text())["seed"] == 2


def test_evaluate_batch_must_answer_every_candidate_in_order(tmp_path):
    """The contract of evaluate_batch: one Evaluation per candidate, in the order given."""
    with pytest.raises(ConfigError, match="evaluate_batch"):
        tune(WIDE, lambda cs: [bowl(c) for c in cs[1:]], seed=1, budget=10, state_dir=tmp_path / "1")
    with pytest.raises(ConfigError, match="evaluate_batch"):
        tune(WIDE, lambda cs: [bowl(c) for c in reversed(cs)], seed=1, budget=10, state_dir=tmp_path / "2")


# ------------------------------------------------------------------------------ parallel, progress
def test_local_map_returns_results_in_the_order_of_the_items():
    """Determinism: with 2 spawned workers, the later items finish first, yet the results
    come in the order of the items."""
    assert local_map(square_after, range(6), 2) == [0, 1, 4, 9, 16, 25]
    assert local_map(square_after, [3, 1], 1) == [9, 1]


def test_dask_map_returns_results_in_the_order_of_the_items():
    """dask.distributed Client.map/gather on an in-process LocalCluster, in order."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=3, processes=False, dashboard_address=None) as cluster:
        assert dask_map(square_after, range(6), cluster.scheduler_address) == [0, 1, 4, 9, 16, 25]
        with Client(cluster) as client:
            assert dask_map(square_after, [2, 5], client) == [4, 25]
            assert client.status == "running"  # a caller's client is left open


def test_tqdm_progress_shows_the_best_so_far():
    """The helper: a bar of evaluations, the best value so far in its postfix."""
    out = io.StringIO()
    p = tqdm_progress(12, "toy", file=out)
    p(0, 6, math.inf)
    p(1, 12, 0.125)
    p.close()
    text = out.getvalue()
    assert "toy" in text and "none feasible" in text and "best 0.125" in text and "12/12" in text
