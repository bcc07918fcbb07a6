"""``workbench tune`` end to end: the tuning problem, the tuned design file, seeds, resume, the CLI.

Sources: the issue "workbench tune" (its list of tests: a candidate that violates Theorem 1
is rejected before any simulation; the tuned file reloads and verifies and its comment block
states the objective, C_d, optimiser and seed, evaluations, before and after; same seed same
result; resume equal to an uninterrupted run; bad input exits 2 with one line and writes
nothing; at hover and on the figure-8 the tuned gains beat the paper's); the module
docstrings of workbench/tuning/run.py, problem.py and output.py; the exit codes of
``workbench tune`` (workbench/cli.py ``_cmd_tune``: 0 tuned and verified, 1 none feasible and
verified, 2 bad input).

The fast tests run on shortened copies of the studies (6 s instead of 30 s, the RMS window
from 2 s), in this process (``workers=1``), with one build cache for the module so the
compiled tunable loop is built once. The slow ones run the studies as they are.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbench import cli
from workbench.design import load_design
from workbench.tuning import run as tuning_run
from workbench.tuning.admissible import gain_layout
from workbench.tuning.run import TuningSettings, build_problem, tune_design

ROOT = Path(__file__).resolve().parents[1]
JIANG = ROOT / "designs" / "jiang2019"
LQR = JIANG / "lqr_output_ism.yaml"
HINF = JIANG / "hinf_output_ism.yaml"
PP = JIANG / "pp_output_ism.yaml"
BUDGET = 30  # three generations of CMA's default population (10 for 8 gains): seed 0 finds feasible gains


def _short_study(src: Path, dest: Path, *, duration: float = 6.0, window_start: float = 2.0,
                 montecarlo: bool = True) -> Path:
    """A copy of the study ``src`` with a shorter scenario and absolute paths."""
    data = yaml.safe_load(src.read_text(encoding="utf-8"))
    data["airframe"] = str((src.parent / data["airframe"]).resolve())
    data["designs"] = [str((src.parent / d).resolve()) for d in data["designs"]]
    data.pop("published", None)
    data["scenario"]["duration"] = duration
    data["metrics"]["window_start"] = window_start
    if not montecarlo:
        data.pop("montecarlo", None)
    dest.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return dest


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """The module's directory: the short hover study, the build cache, the output dirs."""
    d = tmp_path_factory.mktemp("tune")
    study = _short_study(JIANG / "study_hover.yaml", d / "hover_short.yaml")
    return {"dir": d, "study": study, "cache": d / "cache"}


def _settings(work, design=LQR, **kw) -> TuningSettings:
    return TuningSettings(design=str(design), study=str(work["study"]), **({"budget": BUDGET} | kw))


def _tune(work, out_name: str, **kw):
    return tune_design(_settings(work, **kw), work["dir"] / out_name, workers=1, progress=False,
                       cache_dir=work["cache"])


@pytest.fixture(scope="module")
def reference(work):
    """One uninterrupted tune of lqr_output_ism in the short hover study, seed 0."""
    outcome = _tune(work, "ref")
    return outcome, work["dir"] / "ref"


def _json(out: Path) -> dict:
    return json.loads((out / "tune.json").read_text(encoding="utf-8"))


def _evaluations(out: Path) -> list[dict]:
    """evaluations.jsonl (without an evaluation's timing, should a record carry one)."""
    recs = [json.loads(s) for s in (out / "state" / "evaluations.jsonl").read_text().splitlines()]
    for r in recs:
        r["info"].pop("seconds", None)
    return recs


def _untimed(data: dict) -> dict:
    """tune.json without its timing: the run's wall time (and the best evaluation's, if any)."""
    out = {k: v for k, v in data.items() if k != "seconds"}
    if out.get("after"):
        out["after"] = {k: v for k, v in out["after"].items() if k != "seconds"}
    return out


# ----------------------------------------------------------------------------- 1. admissibility first
def test_theorem1_violation_rejected_without_simulation(work):
    """Issue item: "a candidate that violates Theorem 1 is rejected without being simulated"
    (problem.py step 1). The design's own gains, alpha = beta = 2 with C_d = 1, violate
    Theorem 1 (alpha - beta^2/2 - ||G B_d|| C_d = 2 - 2 - ||G B_d|| < 0.05): feasible False at
    stage "admissibility", the reachability constraint violated, and no run was made. The
    counter is shown to count: the same gains with ``simulate_inadmissible`` (the report's
    "before") are simulated once and stay infeasible."""
    problem = build_problem(_settings(work), cache_dir=work["cache"])
    assert problem.simulated == 0
    ev = problem.evaluate(problem.initial)
    assert ev["feasible"] is False
    assert ev["stage"] == "admissibility"
    assert ev["objective"] == float("inf")
    assert ev["constraints"]["position.reachability"] > 0
    assert ev["runs"] == [] and ev["terms"] == {}
    assert problem.simulated == 0

    before = problem.evaluate(problem.initial, simulate_inadmissible=True)
    assert problem.simulated == 1  # the nominal scenario, no Monte Carlo draws
    assert before["feasible"] is False and before["stage"] == "admissibility"
    assert before["terms"]["e_P"] > 0 and len(before["runs"]) == 1


def test_a_measured_cd_per_channel_reaches_the_workers_problem(work):
    """A bug found on the servo study: with ``--disturbance-rate-bound measured`` and
    ``--workers 2`` every worker refused its settings ("expected a finite number >= 0"),
    because tune_design hands them the measured C_d as sorted (channel, value) pairs (a
    hashable TuningSettings). Source: the C_d stated is the C_d used: the worker's problem
    built from those pairs checks Theorem 1 with them, per channel."""
    pairs = (("position", 3.5), ("yaw", 0.25))
    problem = build_problem(_settings(work, disturbance_rate_bound=pairs), cache_dir=work["cache"])
    assert problem.admissibility(problem.initial).disturbance_rate_bound == dict(pairs)


def test_an_infeasible_run_is_graded_so_the_search_can_leave_it():
    """A plateau found on the servo study: every candidate there saturated, each with the
    violation 1, so that CMA-ES ranked them all alike and found no feasible one in 240
    evaluations, though one existed (position alpha 2, beta 0.5, yaw alpha 1, beta 0.3).
    Source: run_violation's definition, worked by hand: a divergence at 7.5 s of 30 s is
    1 + 0.75; a command 55 % of the window at its rate limit is 0.55 - 0.05; 30 % of a
    command's variance above its cut-off is 0.3 - 0.1; an ``ok`` run is 0; and a run nearer
    the constraint is ranked better."""
    from types import SimpleNamespace

    from workbench.tuning.problem import run_violation

    def m(actuation="ok", diverged=False, t=None, amp=(0, 0, 0, 0), rate=(0, 0, 0, 0), hf=(0, 0, 0, 0)):
        return SimpleNamespace(actuation=actuation, diverged=diverged, divergence_time=t, at_amplitude_limit=amp,
                               at_rate_limit=rate, high_frequency_power=hf)

    assert run_violation(m(diverged=True, t=7.5), 30.0) == pytest.approx(1.75)
    assert run_violation(m(diverged=True, t=29.0), 30.0) == pytest.approx(1 + 1 / 30)
    assert run_violation(m("saturated", amp=(0, 0.2, 0, 0.5), rate=(0.55, 0, 0, 0)), 30.0) == pytest.approx(0.5)
    assert run_violation(m("chattering", hf=(0.3, 0.05, 0, 0)), 30.0) == pytest.approx(0.2)
    assert run_violation(m(), 30.0) == 0.0
    assert run_violation(m("saturated", amp=(0, 0, 0, 0.06)), 30.0) == pytest.approx(0.01)
    assert run_violation(m("saturated", amp=(0, 0, 0, 0.051)), 30.0) == pytest.approx(1e-3)  # never free
    assert run_violation(m("saturated", amp=(0, 0, 0, 0.3)), 30.0) < run_violation(m("saturated", rate=(0.9, 0, 0, 0)), 30.0) \
        < run_violation(m(diverged=True, t=29.9), 30.0) < run_violation(m(diverged=True, t=3.0), 30.0)


# ----------------------------------------------------------------------------- 2. the tuned file
def test_tuned_file_reloads_and_verifies(work, reference, capsys):
    """Issue item: "the tuned file reloads and verifies" and its comment block states the
    objective, C_d, the optimiser and its seed, the evaluations, before and after
    (output.py). ``workbench verify`` passes it both in the paper's ideal plant and in the
    study it was tuned in; ``load_design`` of it gives the tuned gains of tune.json."""
    outcome, out = reference
    assert outcome.ok
    data = _json(out)
    assert data["ok"] is True and data["rejected_by_verify"] == []
    path = out / "lqr_output_ism_tuned.yaml"
    assert outcome.files["design"] == path

    assert cli.main(["verify", str(path)]) == 0
    assert cli.main(["verify", str(path), "--study", str(work["study"])]) == 0
    capsys.readouterr()

    design = load_design(path)
    assert design.name == "lqr_output_ism_tuned"
    layout = gain_layout(design)
    assert [s.name for s in layout] == data["names"]
    np.testing.assert_array_equal([s.value for s in layout], data["tuned"])  # exactly: repr round trip
    assert not np.allclose(data["tuned"], data["initial"])

    text = path.read_text(encoding="utf-8")
    comment = [ln for ln in text.splitlines() if ln.startswith("#")]
    block = "\n".join(comment)
    assert text.startswith("# ") and len(comment) >= 8
    assert "Objective (minimised)" in block and "J = e_P + 1 m/rad * e_psi + 0.001 m" in block
    cd_line = next(ln for ln in comment if "C_d used" in ln)
    assert "position 1, yaw 1" in cd_line, cd_line  # the design's C_d = 1, the number and where it came from
    assert "Optimiser: cma-es, seed 0" in block
    assert f"{BUDGET} evaluations (budget {BUDGET})" in block
    before = next(ln for ln in comment if ln.startswith("# Before"))
    after = next(ln for ln in comment if ln.startswith("# After"))
    assert f"e_P {data['before']['terms']['e_P']:.4g} m" in before and "infeasible at admissibility" in before
    assert f"e_P {data['after']['terms']['e_P']:.4g} m" in after and "(feasible)" in after
    assert data["after"]["terms"]["e_P"] < data["before"]["terms"]["e_P"]
    assert "workbench verify in the study's scenario: PASS" in block
    assert (out / "tune_report.html").is_file()


# ----------------------------------------------------------------------------- 3. seeds
def test_same_seed_same_result_other_seed_other_candidates(work, reference):
    """Issue item: "same seed, same tuned numbers" (optimizer.py, Randomness: CMA samples
    with its own generator seeded from the seed). A second run with seed 0 into another
    directory gives the same tuned values and evaluations, bit for bit; seed 1 gives other
    candidates from the first generation on."""
    _, ref = reference
    again = _tune(work, "same_seed")
    assert again.ok
    a, b = _json(ref), _json(work["dir"] / "same_seed")
    assert a["tuned"] == b["tuned"]
    assert a["optimizer"]["evaluations"] == b["optimizer"]["evaluations"] == BUDGET
    assert _untimed(a) == _untimed(b)
    assert _evaluations(ref) == _evaluations(work["dir"] / "same_seed")

    _tune(work, "seed1", seed=1, budget=10)  # one generation: the candidates are what differs
    first = [e["values"] for e in _evaluations(ref)[:10]]
    other = [e["values"] for e in _evaluations(work["dir"] / "seed1")]
    assert len(other) == 10
    assert all(x != y for x, y in zip(first, other, strict=True))


# ----------------------------------------------------------------------------- 4. resume
def test_resumed_tune_equals_uninterrupted(work, reference, monkeypatch):
    """Issue item: "a resumed tune gives the same result as an uninterrupted one"
    (optimizer.py, Files in state_dir: a Ctrl-C loses only the running generation). The run
    is interrupted by a KeyboardInterrupt in the 2nd generation's 3rd evaluation, then
    resumed with ``resume=True``: tune.json (but its wall time), the evaluations (but their
    times) and the tuned design file's bytes equal those of the uninterrupted run."""
    _, ref = reference
    real = tuning_run.evaluate_gains
    calls = []

    def interrupted(args):
        calls.append(1)
        if len(calls) == 13:  # generation 1 (the 2nd), its 3rd candidate
            raise KeyboardInterrupt
        return real(args)

    out = work["dir"] / "resumed"
    monkeypatch.setattr(tuning_run, "evaluate_gains", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _tune(work, "resumed")
    monkeypatch.setattr(tuning_run, "evaluate_gains", real)
    assert len(calls) == 13
    assert not (out / "tune.json").exists() and not (out / "lqr_output_ism_tuned.yaml").exists()
    assert len(json.loads((out / "state" / "history.json").read_text())) == 1
    assert len(_evaluations(out)) == 10  # the committed first generation only

    with pytest.raises(Exception, match="resume"):  # the state is not silently overwritten
        _tune(work, "resumed")
    outcome = tune_design(_settings(work), out, workers=1, progress=False, cache_dir=work["cache"], resume=True)
    assert outcome.ok
    a, b = _json(ref), _json(out)
    assert b["tuned"] == a["tuned"]
    assert b["optimizer"]["evaluations"] == a["optimizer"]["evaluations"] == BUDGET
    assert _untimed(b) == _untimed(a)
    assert _evaluations(out) == _evaluations(ref)
    assert (out / "lqr_output_ism_tuned.yaml").read_bytes() == (ref / "lqr_output_ism_tuned.yaml").read_bytes()


# ----------------------------------------------------------------------------- 5. the CLI's bad input
def _bad_input_cases(work):
    study = str(work["study"])
    no_mc = str(_short_study(JIANG / "study_hover.yaml", work["dir"] / "hover_no_mc.yaml", montecarlo=False))
    return {
        "budget 0": ([str(LQR), "--study", study, "--budget", "0"], "--budget"),
        "samples -1": ([str(LQR), "--study", study, "--samples", "-1"], "--samples"),
        "rate bound abc": ([str(LQR), "--study", study, "--disturbance-rate-bound", "abc"],
                           "--disturbance-rate-bound"),
        "rate bound -1": ([str(LQR), "--study", study, "--disturbance-rate-bound", "-1"],
                          "--disturbance-rate-bound"),
        "not an ISM design": ([str(JIANG / "pp.yaml"), "--study", study], "no tunable sliding-law gain"),
        "no design file": ([str(work["dir"] / "missing.yaml"), "--study", study], "missing.yaml"),
        "samples without montecarlo": ([str(LQR), "--study", no_mc, "--samples", "2"], "montecarlo"),
    }


def test_cli_bad_input_exits_2_one_line_nothing_written(work, capsys):
    """Issue item: bad input exits 2 with one line and writes nothing (cli.py ``_cmd_tune``,
    ``main``: a WorkbenchError is ``error: ...`` on stderr, exit 2). Each case: exit 2,
    nothing on stdout, exactly one line on stderr that names the cause, and the output
    directory is absent or empty."""
    for label, (args, cause) in _bad_input_cases(work).items():
        out = work["dir"] / f"bad_{label.replace(' ', '_')}"
        code = cli.main(["tune", *args, "-o", str(out), "--quiet", "--workers", "1"])
        captured = capsys.readouterr()
        assert code == 2, (label, captured.err)
        assert captured.out == "", label
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and cause in lines[0], (label, captured.err)
        assert not out.exists() or not any(out.iterdir()), (label, sorted(p.name for p in out.iterdir()))
    # the contrast of the last case: the study with its montecarlo section gives the draws
    problem = build_problem(_settings(work, n_samples=2), cache_dir=work["cache"])
    assert [c.label for c in problem.cases] == ["nominal", "sample 0", "sample 1"]
    assert problem.simulated == 0


# ----------------------------------------------------------------------------- 6, 7. the paper's airframe
def _best_feasible(out: Path) -> dict:
    recs = [json.loads(s) for s in (out / "state" / "evaluations.jsonl").read_text().splitlines()]
    feasible = [r for r in recs if r["feasible"]]
    return min(feasible, key=lambda r: r["objective"])


@pytest.mark.slow
def test_hover_lqr_output_ism_tuned_below_1cm(tmp_path):
    """Issue: at hover under the paper's wind (designs/jiang2019/study_hover.yaml, 30 s, the
    RMS window from 10 s) the output ISM with the paper's alpha = beta = 2 is a limit cycle
    of centimetres, and gains that satisfy Theorem 1 with a margin bring it under a
    centimetre. For LQR + output ISM: windowed RMS position error 0.0612 m with the design's
    gains (measured: the "before" of tune.json), 0.00919 m tuned (seed 0, budget 200, the
    default; 0.00963 m with budget 30 or 60: the search plateaus just under a centimetre
    with the default weights), and the tuned design passes the whole of verify (exit 0)."""
    out = tmp_path / "out"
    code = cli.main(["tune", str(LQR), "--study", str(JIANG / "study_hover.yaml"), "-o", str(out),
                     "--budget", "200", "--workers", "2", "--quiet"])
    assert code == 0
    data = _json(out)
    assert data["ok"] is True
    assert data["before"]["terms"]["e_P"] == pytest.approx(0.0612, abs=5e-4)
    assert data["after"]["terms"]["e_P"] < 0.01
    assert data["verification"]["passed"] is True
    assert cli.main(["verify", str(out / "lqr_output_ism_tuned.yaml"),
                     "--study", str(JIANG / "study_hover.yaml")]) == 0


@pytest.mark.slow
def test_hover_pp_output_ism_below_1cm_but_not_certifiable(tmp_path, capsys):
    """Issue: the paper's method (PP + output ISM) at hover, about 0.2 m with alpha = beta = 2
    (measured 0.2415 m windowed). The tuner finds gains with e_P < 1 cm that are feasible by
    simulation (Theorem 1 with margin, actuation ok, no divergence; measured 0.00779 m,
    budget 60, seed 0), but none is certifiable: the pole-placement nominal fails verify's
    lateral phase margin (35.9 deg < 45) and the disk margins, which do not depend on the
    sliding-law gains. So the command exits 1, tune.json says ok False and names the failing
    checks of every rejected candidate in ``rejected_by_verify``, and no tuned design is
    claimed."""
    out = tmp_path / "out"
    code = cli.main(["tune", str(PP), "--study", str(JIANG / "study_hover.yaml"), "-o", str(out),
                     "--budget", "60", "--workers", "2", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1
    assert "no candidate was both feasible and passed verify" in err
    data = _json(out)
    assert data["ok"] is False and data["tuned"] is None and data["after"] is None
    assert data["before"]["terms"]["e_P"] == pytest.approx(0.2415, abs=5e-3)
    best = _best_feasible(out)
    assert best["info"]["terms"]["e_P"] < 0.01
    rejected = data["rejected_by_verify"]
    assert rejected and rejected[0]["values"] == list(best["values"].values())
    for r in rejected:
        assert {"phase_margin[lat]", "disk_margin[lat]", "disk_margin[all]"} <= set(r["failed"]), r
    assert not (out / "pp_output_ism_tuned.yaml").exists()
    report = (out / "tune_report.html").read_text(encoding="utf-8")
    assert "no tuned design is claimed" in report


@pytest.mark.slow
@pytest.mark.parametrize("design", [LQR, HINF], ids=["lqr_output_ism", "hinf_output_ism"])
def test_figure8_tuned_halves_the_error(design, tmp_path):
    """Issue: on the paper's figure-8 (designs/jiang2019/study.yaml, 30 s, window from 10 s)
    the tuned gains beat the design's alpha = beta = 2 by at least 50 % in windowed RMS
    position error, stay admissible (Theorem 1 with the margin, every constraint at the
    optimum passes) and pass verify. Measured (seed 0, budget 100): LQR 0.0937 -> 0.0379 m
    (-60 %), H-infinity 0.390 -> 0.0969 m (-75 %)."""
    out = tmp_path / "out"
    code = cli.main(["tune", str(design), "--study", str(JIANG / "study.yaml"), "-o", str(out),
                     "--budget", "100", "--workers", "2", "--quiet"])
    assert code == 0
    data = _json(out)
    before, after = data["before"]["terms"]["e_P"], data["after"]["terms"]["e_P"]
    assert after <= 0.5 * before, (before, after)
    assert data["after"]["feasible"] is True
    assert all(c["passed"] for c in data["constraints_at_optimum"])
    assert data["verification"]["passed"] is True
