"""A seeded, resumable CMA-ES driver for a handful of bounded controller gains.

**Why CMA-ES** (the ``cma`` package, 4.x, N. Hansen's reference implementation). The gains
are few (2 to 12), continuous, bounded and spread over decades (searched in log10). The
objective is a closed-loop simulation: no gradient, noisy (Monte Carlo draws of wind,
sensors, plant) and not smooth (sliding-mode switching, saturation, a diverged run). CMA-ES
is derivative free, uses only the ranking of the candidates (robust to noise, bad scaling
and penalties), learns a full covariance (correlated gains, e.g. a pole pair) and asks for
a whole generation at once: the batch that runs in parallel. ``cma`` handles box bounds,
samples from a generator it is handed, pickles its whole state (hence resume) and is well
kept. optuna's TPE suits mixed or categorical spaces and many cheap trials; its CMA sampler
adds a study database that resume does not need here.

**Coordinates.** CMA works in the box ``[0, 10]^n``. A :class:`Parameter` with ``log=True``
maps ``value -> z = 10 (log10 value - log10 lower) / (log10 upper - log10 lower)``, with
``log=False`` ``z = 10 (value - lower) / (upper - lower)``. The default ``sigma0=2`` is a
fifth of every range (1.2 decades on ``[1e-3, 1e3]``).

**Infeasible candidates, failures.** An :class:`Evaluation` says ``feasible`` and may give
``constraints`` (``g <= 0`` satisfied, ``max(0, g)`` the violation; a non-finite ``g`` is
stored as ``+inf``). For the ranking (the best, the history) a candidate counts as
``+inf`` unless it is feasible with a finite objective; a non-finite objective (a failed
run) is stored as ``+inf``. CMA is never told ``inf``: it gets :func:`penalised_objectives`,
``worst + 1 + sum of violations`` (each capped at ``VIOLATION_CAP``), ``worst`` the largest
objective of the generation's feasible candidates (else of the run's so far, else 0): every
infeasible candidate ranks behind every feasible one, the less violated first.

**Randomness.** CMA's ``'seed'`` option seeds numpy's *global* generator, which the
objective or a library in the process may also draw from, and which a pickled CMA stops
sharing when reloaded (it reloads a copy). So CMA samples with ``randn`` of its own
``np.random.RandomState``, seeded from ``seed`` through ``np.random.SeedSequence``, and gets
``'seed': nan`` (CMA: "do nothing"): a seed gives the same candidates whatever the
objective draws, with or without a resume.

**Files in state_dir.** ``tune.json`` (the run: space, seed, popsize, sigma0, optimiser and
version; resume refuses another); ``evaluations.jsonl`` (one line per evaluation:
generation, index, values by name, objective, feasible, constraints, info; a non-finite
number is ``null``), appended after each generation; ``history.json`` (per generation: the
evaluations count, the generation's best and median, the best so far, sigma) and
``cma_state.pkl`` (CMA's pickled state, the generation and evaluation counts), each
replaced atomically (a temporary file, then ``os.replace``). ``cma_state.pkl`` is written
last: it is the commit point, and a resume drops the lines past its count (a generation
that was running, a torn line). A Ctrl-C or a crash loses only the running generation.
"""

from __future__ import annotations

import json
import math
import os
import pickle
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ..campaign.pool import worker_pool
from ..config import check_int, check_real, check_seed
from ..errors import ConfigError, SimulationError

__all__ = ["OPTIMIZER", "VIOLATION_CAP", "Parameter", "SearchSpace", "Candidate", "Evaluation", "TuneResult",
           "penalised_objectives", "tune", "tqdm_progress", "local_map", "dask_map"]

#: the optimiser's name, as stored in the results
OPTIMIZER = "cma-es"
Z_MAX = 10.0  #: the internal box of every coordinate is [0, Z_MAX]
VIOLATION_CAP = 1e9  #: the largest violation of one constraint counted in the penalty
FORMAT = "workbench.tuning/1"  #: tune.json's format


# ============================================================================== space
@dataclass(frozen=True)
class Parameter:
    """A gain in ``[lower, upper]``, started at ``initial``, searched in log10 if ``log``."""

    name: str
    lower: float
    upper: float
    initial: float
    log: bool = True

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"expected a non-empty name, found {self.name!r:.40}", key="Parameter.name")
        for what in ("lower", "upper", "initial"):
            object.__setattr__(self, what, check_real(getattr(self, what), f"{self.name}.{what}"))
        if not self.lower < self.upper:
            raise ConfigError(f"{self.name}: expected lower < upper, found [{self.lower}, {self.upper}]")
        if self.log and self.lower <= 0:
            raise ConfigError(f"{self.name}: a log-scaled parameter needs lower > 0, found {self.lower}")
        if not self.lower <= self.initial <= self.upper:
            raise ConfigError(f"{self.name}: initial {self.initial} is outside [{self.lower}, {self.upper}]")
        object.__setattr__(self, "log", bool(self.log))

    def _ends(self) -> tuple[float, float]:
        return (math.log10(self.lower), math.log10(self.upper)) if self.log else (self.lower, self.upper)

    def to_internal(self, value: float) -> float:
        (lo, hi), v = self._ends(), math.log10(value) if self.log else float(value)
        return Z_MAX * (v - lo) / (hi - lo)

    def to_value(self, z: float) -> float:
        (lo, hi), z = self._ends(), float(z)
        v = lo + (hi - lo) * z / Z_MAX
        return float(min(max(10.0**v if self.log else v, self.lower), self.upper))


class SearchSpace:
    """The parameters, in order: values (the user's units) <-> CMA's internal ``[0, 10]^n``."""

    def __init__(self, parameters: Iterable[Parameter]):
        self.parameters = tuple(parameters)
        if not self.parameters or not all(isinstance(p, Parameter) for p in self.parameters):
            raise ConfigError("expected one or more Parameter", key="parameters")
        if len(set(self.names)) != len(self.names):
            raise ConfigError(f"parameter names repeat: {list(self.names)}", key="parameters")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def initial(self) -> np.ndarray:
        return np.array([p.initial for p in self.parameters])

    def __repr__(self) -> str:
        return f"SearchSpace({', '.join(self.names)})"

    def to_internal(self, values: Sequence[float]) -> np.ndarray:
        values = self._vector(values, "values")
        return np.array([p.to_internal(v) for p, v in zip(self.parameters, values)])

    def to_values(self, z: Sequence[float]) -> np.ndarray:
        """Values of internal coordinates ``z``, clipped into each parameter's bounds."""
        z = self._vector(z, "z")
        return np.array([p.to_value(zi) for p, zi in zip(self.parameters, z)])

    def describe(self) -> list[dict[str, Any]]:
        return [{"name": p.name, "lower": p.lower, "upper": p.upper, "initial": p.initial, "log": p.log}
                for p in self.parameters]

    def _vector(self, x, what: str) -> np.ndarray:
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (len(self.names),) or not np.all(np.isfinite(x)):
            raise ConfigError(f"expected {len(self.names)} finite numbers, found {x.tolist()!r:.80}", key=what)
        return x


# ============================================================================== evaluations
@dataclass(frozen=True, eq=False)
class Candidate:
    """Evaluation ``index`` (0, 1, ... over the run) of ``generation``, at ``values`` (space order)."""

    index: int
    generation: int
    values: np.ndarray

    def __post_init__(self):  # a read-only copy: an objective cannot change what is recorded
        object.__setattr__(self, "values", np.array(self.values, dtype=float))
        self.values.setflags(write=False)

    def __eq__(self, other):
        return (isinstance(other, Candidate) and (self.index, self.generation) == (other.index, other.generation)
                and np.array_equal(self.values, other.values))


@dataclass(frozen=True)
class Evaluation:
    """What the objective said of a candidate (stored normalised: see :func:`_normalised`)."""

    candidate: Candidate
    objective: float
    feasible: bool = True
    constraints: dict[str, float] | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def ranked(self) -> float:
        """The objective for the ranking: ``+inf`` unless feasible with a finite objective."""
        return self.objective if self.feasible and math.isfinite(self.objective) else math.inf

    @property
    def violation(self) -> float:
        """Sum of ``max(0, g)`` over the constraints, each capped at ``VIOLATION_CAP``."""
        return float(sum(min(max(0.0, g), VIOLATION_CAP) for g in (self.constraints or {}).values()))

    def to_record(self, names: Sequence[str]) -> dict[str, Any]:
        c = self.candidate
        return {"generation": c.generation, "index": c.index, "values": {n: float(v) for n, v in zip(names, c.values)},
                "objective": _plain(self.objective, "objective"), "feasible": self.feasible,
                "constraints": _plain(self.constraints, "constraints"), "info": self.info}

    @classmethod
    def from_record(cls, rec: dict[str, Any], names: Sequence[str]) -> Evaluation:
        inf = lambda v: math.inf if v is None else float(v)  # noqa: E731
        cand = Candidate(int(rec["index"]), int(rec["generation"]), np.array([float(rec["values"][n]) for n in names]))
        cons = rec["constraints"]
        return cls(cand, inf(rec["objective"]), bool(rec["feasible"]),
                   None if cons is None else {k: inf(v) for k, v in cons.items()}, rec["info"])


def _plain(x, where: str):
    """``x`` as JSON keeps it (numpy -> Python, tuples -> lists, non-finite floats -> None)."""
    if isinstance(x, np.ndarray):
        x = x.tolist()
    elif isinstance(x, np.generic):
        x = x.item()
    if x is None or isinstance(x, (bool, int, str)):
        return x
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): _plain(v, f"{where}.{k}") for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(x)]
    raise ConfigError(f"expected JSON-like data (numbers, strings, lists, dicts), found {type(x).__name__}",
                      key=where)


def _normalised(ev: Evaluation, cand: Candidate) -> Evaluation:
    """The evaluation as stored and as read back: float objective (non-finite -> +inf),
    float constraints (non-finite -> +inf, violated), JSON-plain info."""
    if not isinstance(ev, Evaluation) or ev.candidate.index != cand.index:
        raise ConfigError(f"expected the Evaluation of candidate {cand.index} (in the order given), "
                          f"found {ev!r:.80}", key="evaluate_batch")
    num = lambda v: float(v) if math.isfinite(float(v)) else math.inf  # noqa: E731
    cons = None if ev.constraints is None else {str(k): num(v) for k, v in ev.constraints.items()}
    return Evaluation(cand, num(ev.objective), bool(ev.feasible), cons, _plain(dict(ev.info), "info"))


def penalised_objectives(evaluations: Sequence[Evaluation], fallback: float = 0.0) -> list[float]:
    """The finite values CMA is told: a feasible finite objective as it is, else
    ``worst + 1 + violation``, ``worst`` the largest feasible finite objective among
    ``evaluations`` (``fallback`` if none)."""
    good = [e.ranked for e in evaluations if math.isfinite(e.ranked)]
    worst = max(good) if good else float(fallback)
    return [e.ranked if math.isfinite(e.ranked) else min(worst + 1.0 + e.violation, 1e300) for e in evaluations]


# ============================================================================== result
@dataclass
class TuneResult:
    """The run: the best feasible candidate (None if none was), every evaluation, the history."""

    names: tuple[str, ...]
    best: Candidate | None
    best_evaluation: Evaluation | None
    evaluations: list[Evaluation]
    history: list[dict[str, Any]]
    n_evaluations: int
    n_generations: int
    seed: int
    stop_reason: str
    optimizer: str = OPTIMIZER
    optimizer_version: str = ""

    @property
    def best_values(self) -> dict[str, float] | None:
        return None if self.best is None else {n: float(v) for n, v in zip(self.names, self.best.values)}

    @property
    def best_objective(self) -> float:
        return math.inf if self.best_evaluation is None else self.best_evaluation.objective

    def to_dict(self) -> dict[str, Any]:
        """JSON-plain (non-finite numbers are None)."""
        return {"optimizer": self.optimizer, "optimizer_version": self.optimizer_version, "seed": self.seed,
                "stop_reason": self.stop_reason, "n_evaluations": self.n_evaluations,
                "n_generations": self.n_generations, "best_values": self.best_values,
                "best": None if self.best_evaluation is None else self.best_evaluation.to_record(self.names),
                "history": self.history, "evaluations": [e.to_record(self.names) for e in self.evaluations]}

    def __repr__(self) -> str:
        return (f"TuneResult({self.optimizer} {self.optimizer_version}, seed={self.seed}, "
                f"{self.n_evaluations} evaluations in {self.n_generations} generations, best={self.best_values}, "
                f"objective={self.best_objective:.6g}, stop={self.stop_reason!r})")


# ============================================================================== state on disk
def _cma():
    """The ``cma`` module, imported on first use: it imports matplotlib.pyplot and scipy.stats
    (seconds), which a worker process that only evaluates candidates does not need."""
    import cma

    return cma


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _json(obj) -> bytes:
    return (json.dumps(obj, indent=1, allow_nan=False) + "\n").encode()


def _line(rec) -> str:  # one line of evaluations.jsonl
    return json.dumps(rec, separators=(",", ":"), allow_nan=False) + "\n"


class _Run:
    """The state of a run in memory and in ``state_dir``."""

    def __init__(self, space: SearchSpace, state_dir: Path, fingerprint: dict, rng_seed: int, sigma0: float,
                 popsize: int | None):
        self.space, self.dir, self.fingerprint = space, state_dir, fingerprint
        self.generation, self.evaluations, self.history = 0, [], []
        opts = {"seed": np.nan, "randn": np.random.RandomState(rng_seed).randn, "bounds": [0.0, Z_MAX],
                "verbose": -9, "verb_log": 0, "verb_disp": 0}
        if popsize is not None:
            opts["popsize"] = popsize
        self.es = _cma().CMAEvolutionStrategy(space.to_internal(space.initial).tolist(), sigma0, opts)

    def start(self, resume: bool) -> None:
        d = self.dir
        taken = d.exists() and any(d.iterdir())
        if taken and not resume:
            raise ConfigError(f"{d} already holds a tuning run's files (or others): pass resume=True to continue "
                              "it, or give an empty or new state_dir", key="state_dir")
        if not taken:
            d.mkdir(parents=True, exist_ok=True)
            _write_atomic(d / "tune.json", _json({"format": FORMAT, **self.fingerprint}))
            (d / "evaluations.jsonl").write_bytes(b"")
            return
        try:
            stored = json.loads((d / "tune.json").read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{d} is not a tuning state directory (tune.json: {exc})", key="state_dir") from None
        if differ := [k for k in self.fingerprint if k != "optimizer_version" and stored.get(k) != self.fingerprint[k]]:
            pairs = "; ".join(f"{k}: stored {stored.get(k)!r:.120}, given {self.fingerprint[k]!r:.120}" for k in differ)
            raise ConfigError(f"{d} holds a run of another {', '.join(differ)} ({pairs})", key="state_dir")
        if not (d / "cma_state.pkl").exists():  # stopped before its first generation ended
            (d / "evaluations.jsonl").write_bytes(b"")
            return
        try:
            state = pickle.loads((d / "cma_state.pkl").read_bytes())
            self.es = pickle.loads(state["es"])
            n = state["n_evaluations"]
            lines = (d / "evaluations.jsonl").read_text().splitlines()[:n]
            self.evaluations = [Evaluation.from_record(json.loads(s), self.space.names) for s in lines]
            self.history = json.loads((d / "history.json").read_text())[: state["generation"]]
        except (OSError, ValueError, KeyError, TypeError, pickle.UnpicklingError, EOFError) as exc:
            raise ConfigError(f"{d}: cannot read the tuning state: {type(exc).__name__}: {exc}",
                              key="state_dir") from None
        if len(self.evaluations) != n or len(self.history) != state["generation"]:
            raise ConfigError(f"{d}: evaluations.jsonl or history.json is shorter than cma_state.pkl says",
                              key="state_dir")
        self.generation = state["generation"]
        # drop lines of a generation that was running (or torn) when the run stopped
        _write_atomic(d / "evaluations.jsonl", "".join(_line(e.to_record(self.space.names))
                                                       for e in self.evaluations).encode())

    def record(self, evals: list[Evaluation]) -> None:
        names, g = self.space.names, self.generation
        with open(self.dir / "evaluations.jsonl", "a", encoding="utf-8") as f:
            f.write("".join(_line(e.to_record(names)) for e in evals))
            f.flush()
            os.fsync(f.fileno())
        self.evaluations.extend(evals)
        ranked = np.array([e.ranked for e in evals])
        self.history.append(_plain({"generation": g, "n_evaluations": len(self.evaluations),
                                    "n_feasible": int(np.isfinite(ranked).sum()), "best": float(ranked.min()),
                                    "median": float(np.median(ranked)), "best_so_far": self.best_objective,
                                    "sigma": float(self.es.sigma)}, "history"))
        _write_atomic(self.dir / "history.json", _json(self.history))
        self.generation = g + 1
        _write_atomic(self.dir / "cma_state.pkl", pickle.dumps(
            {"generation": self.generation, "n_evaluations": len(self.evaluations), "es": self.es.pickle_dumps()}))

    @property
    def best(self) -> Evaluation | None:
        """The lowest ranked objective that is finite (the first of equals: deterministic)."""
        return min((e for e in self.evaluations if math.isfinite(e.ranked)), key=lambda e: e.ranked, default=None)

    @property
    def best_objective(self) -> float:
        return math.inf if (b := self.best) is None else b.ranked

    def worst_feasible(self) -> float:
        good = [e.ranked for e in self.evaluations if math.isfinite(e.ranked)]
        return max(good) if good else 0.0


# ============================================================================== the driver
def tune(space: SearchSpace, evaluate_batch: Callable[[list[Candidate]], list[Evaluation]], *, seed: int,
         budget: int, popsize: int | None = None, sigma0: float = 2.0, state_dir: str | os.PathLike[str],
         resume: bool = False, progress: Callable[[int, int, float], Any] | None = None,
         stop: Callable[[int, int, float], bool] | None = None) -> TuneResult:
    """Minimise over ``space`` with CMA-ES (started at the parameters' ``initial`` values),
    one generation per call of ``evaluate_batch``.

    ``evaluate_batch(list[Candidate]) -> list[Evaluation]`` answers every candidate in the
    order given; it may evaluate them in parallel (:func:`local_map`, :func:`dask_map`).
    ``seed`` seeds CMA's own generator: the same seed, space, ``popsize`` and ``sigma0`` give
    the same candidates. ``budget`` counts evaluations: the run stops after the first
    generation that reaches it, or on CMA's own termination criteria (``es.stop()``), or
    when ``stop(generation, n_evaluations, best_objective)`` (asked before every generation
    after the first) says True. ``popsize`` is CMA's ``4 + floor(3 ln n)`` if None;
    ``sigma0`` is CMA's initial step in internal units (the box is ``[0, 10]``).

    The state goes to ``state_dir`` after every generation (module docstring). ``resume``
    continues the run there (a new run if it is empty or missing); without it a non-empty
    ``state_dir`` is a ConfigError, as is a stored run of another space, seed, popsize or
    sigma0. A larger ``budget`` extends a finished run. ``progress(generation,
    n_evaluations, best_objective)`` is called after every generation (``best_objective`` is
    inf while none is feasible) and its ``close()``, if it has one, at the end. A
    KeyboardInterrupt or error in ``evaluate_batch`` propagates; what was on disk stays.
    """
    if not isinstance(space, SearchSpace):
        raise ConfigError(f"expected a SearchSpace, found {type(space).__name__}", key="space")
    seed, budget = check_seed(seed), check_int(budget, "budget", 1)
    popsize = None if popsize is None else check_int(popsize, "popsize", 2)
    sigma0 = check_real(sigma0, "sigma0", positive=True)
    fingerprint = {"space": space.describe(), "seed": seed, "popsize": popsize, "sigma0": sigma0,
                   "optimizer": OPTIMIZER, "optimizer_version": _cma().__version__}
    rng_seed = int(np.random.SeedSequence(seed).generate_state(1)[0])
    run = _Run(space, Path(state_dir), fingerprint, rng_seed, sigma0, popsize)
    run.start(resume)
    try:
        if progress is not None and run.generation:
            progress(run.generation - 1, len(run.evaluations), run.best_objective)
        while True:
            if len(run.evaluations) >= budget:
                reason = "budget"
                break
            if cma_stop := run.es.stop():
                reason = "cma: " + ", ".join(sorted(cma_stop))
                break
            if stop is not None and run.generation and stop(run.generation - 1, len(run.evaluations),
                                                           run.best_objective):
                reason = "stop callback"
                break
            z = run.es.ask()
            first = len(run.evaluations)
            cands = [Candidate(first + i, run.generation, space.to_values(x)) for i, x in enumerate(z)]
            got = list(evaluate_batch(list(cands)))
            if len(got) != len(cands):
                raise ConfigError(f"expected {len(cands)} evaluations, found {len(got)}", key="evaluate_batch")
            evals = [_normalised(e, c) for e, c in zip(got, cands)]
            run.es.tell(z, penalised_objectives(evals, run.worst_feasible()))
            run.record(evals)
            if progress is not None:
                progress(run.generation - 1, len(run.evaluations), run.best_objective)
    finally:
        if hasattr(progress, "close"):
            progress.close()
    best = run.best
    return TuneResult(space.names, None if best is None else best.candidate, best, list(run.evaluations),
                      list(run.history), len(run.evaluations), run.generation, seed, reason,
                      optimizer_version=fingerprint["optimizer_version"])


# ============================================================================== progress
class _TqdmProgress:
    def __init__(self, budget: int, label: str, file=None):
        self.bar = tqdm(total=budget, desc=label, unit="eval", file=file, dynamic_ncols=True)

    def __call__(self, generation: int, n_evaluations: int, best_objective: float) -> None:
        self.bar.update(max(0, n_evaluations - self.bar.n))
        best = f"{best_objective:.6g}" if math.isfinite(best_objective) else "none feasible"
        self.bar.set_postfix_str(f"gen {generation}, best {best}")

    def close(self) -> None:
        self.bar.close()


def tqdm_progress(budget: int, label: str = "tune", *, file=None) -> _TqdmProgress:
    """A ``progress`` for :func:`tune`: a tqdm bar of evaluations, the best so far after it."""
    return _TqdmProgress(check_int(budget, "budget", 1), label, file)


# ============================================================================== parallel maps
def local_map(fn: Callable[[Any], Any], items: Iterable[Any], workers: int | None = None, *,
              executor: Executor | None = None) -> list:
    """``[fn(x) for x in items]`` on ``workers`` local processes (spawned, as the campaigns'),
    results in the order of ``items``. ``fn`` and the items must pickle (``fn`` defined at
    module level). ``workers=1`` runs in this process; ``executor`` reuses a pool (e.g. one
    kept across generations, as spawning costs each worker its imports)."""
    items = list(items)
    if executor is not None:
        return list(executor.map(fn, items))
    n = check_int(workers or os.cpu_count() or 1, "workers", 1)
    if n == 1:
        return [fn(x) for x in items]
    with worker_pool(min(n, max(1, len(items)))) as pool:  # on an error or Ctrl-C the queued items do not run
        return list(pool.map(fn, items))


def dask_map(fn: Callable[[Any], Any], items: Iterable[Any], scheduler_address) -> list:
    """``[fn(x) for x in items]`` on a Dask cluster (its scheduler's address, or a
    ``distributed.Client`` that is left open), results in the order of ``items``."""
    from distributed import Client  # optional: a second of imports, only when a cluster is used

    own = not isinstance(scheduler_address, Client)
    try:
        client = Client(scheduler_address, timeout=30) if own else scheduler_address
    except (OSError, ValueError, TypeError) as exc:
        raise SimulationError(f"cannot reach the Dask scheduler at {scheduler_address!r}: {exc}") from exc
    futures = []
    try:
        futures = client.map(fn, list(items), pure=False)
        return client.gather(futures)
    except BaseException:  # a Ctrl-C: do not leave the batch running on the cluster
        client.cancel(futures)
        raise
    finally:
        if own:
            client.close()
