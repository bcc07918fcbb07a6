"""``workbench tune --nominal``: the nominal design's poles or LQR weights tuned with the sliding gains.

Sources: the issue "workbench tune" (an optional ``--nominal`` that also tunes "the nominal
design's knobs: its poles, or its LQR/H-infinity weights"; PP + output ISM cannot be
certified without it: its poles fail verify's lateral phase margin whatever the sliding
gains); the module docstring of workbench/tuning/nominal.py (the knobs, their names and
bounds, the order of the steps: design, admissibility, the whole of verify before any
simulation, then the runs; H-infinity not supported); docs/tuning.md ("What is tuned").

Oracles: the closed-loop poles of the rebuilt subsystem are the candidate's (eigenvalues of
A + B K, to 1e-9); the rebuilt LQR gain is scipy's Riccati solution for the candidate's Q and
R (``scipy.linalg.solve_continuous_are``, independent of the workbench's synthesis).

The tuning test runs a copy of study_hover.yaml shortened to 4 s (RMS window from 1 s), in
this process, with one build cache for the module.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml

from tests.studies import short_hover_study
from workbench import cli
from workbench.design import load_design
from workbench.errors import ConfigError
from workbench.tuning.nominal import KNOB_FACTOR, apply_nominal, nominal_layout
from workbench.tuning.run import TuningSettings, build_problem, tune_design

ROOT = Path(__file__).resolve().parents[1]
JIANG = ROOT / "designs" / "jiang2019"
AIRFRAME = (ROOT / "models" / "jiang2019.yaml").resolve()


def _mapping(name: str) -> dict:
    return yaml.safe_load((JIANG / f"{name}.yaml").read_text(encoding="utf-8"))


def _write(spec: dict, path: Path) -> Path:
    spec = dict(spec, airframe=str(AIRFRAME))
    path.write_text(yaml.safe_dump(spec, sort_keys=False), encoding="utf-8")
    return path


def _admissible_pp(path: Path) -> Path:
    """pp_output_ism.yaml with alpha = 5, beta = 1 (Theorem 1 holds with C_d = 1 and margin
    0.05): the design's own nominal is then what verify rejects (its margins)."""
    spec = _mapping("pp_output_ism")
    for ch in ("position", "yaw"):
        spec[ch]["ism"]["law"] = {"type": "second_order", "alpha": 5, "beta": 1}
    return _write(spec, path)


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("tune_nominal")
    study = short_hover_study(d)
    return {"dir": d, "study": study, "cache": d / "cache", "pp": _admissible_pp(d / "pp_adm.yaml")}


# ----------------------------------------------------------------------------- layout and round trip
def test_pole_placement_knobs_round_trip(tmp_path):
    """nominal.py, the knobs: the magnitudes of the file's poles, in its order, bounds
    [v / 10, v * 10]. Written back (pole i = -value), the file reloads and the rebuilt
    subsystems' closed-loop poles eig(A + B K) are the candidate's, each once per axis."""
    spec = _mapping("pp_output_ism")
    knobs = nominal_layout(spec)
    assert [k.name for k in knobs] == [f"position.poles[{i}]" for i in range(4)] + ["yaw.poles[0]", "yaw.poles[1]"]
    assert [k.value for k in knobs] == [1, 4, 15, 30, 15, 30]
    assert all(k.lower == k.value / KNOB_FACTOR and k.upper == k.value * KNOB_FACTOR and k.log for k in knobs)
    assert KNOB_FACTOR == 10

    values = [2.5, 0.7, 40.0, 22.0, 11.0, 45.0]
    new = apply_nominal(spec, [k.name for k in knobs], values)
    assert spec["position"]["nominal"]["poles"] == [-1, -4, -15, -30]  # the input is not touched
    assert new["position"]["nominal"]["poles"] == [-2.5, -0.7, -40.0, -22.0]
    assert new["yaw"]["nominal"]["poles"] == [-11.0, -45.0]

    design = load_design(_write(new, tmp_path / "pp_moved.yaml"))
    for channel, poles in (("position", values[:4]), ("yaw", values[4:])):
        ch = design.channel(channel)
        eig = np.sort(np.linalg.eigvals(ch.system.A + ch.system.B @ ch.K).real)
        want = np.sort(np.repeat(-np.asarray(poles), ch.system.m))
        np.testing.assert_allclose(eig, want, rtol=0, atol=1e-9 * np.max(np.abs(want)))
    assert nominal_layout(yaml.safe_load((tmp_path / "pp_moved.yaml").read_text()))[0].value == 2.5


def test_lqr_knobs_round_trip(tmp_path):
    """nominal.py: for lqr the diagonal Q entries and R of each subsystem. The rebuilt gain
    is the Riccati gain of the candidate's weights: K = -R^-1 B^T P with P from scipy."""
    spec = _mapping("lqr_output_ism")
    knobs = nominal_layout(spec)
    assert [k.name for k in knobs] == ([f"position.Q[{i}]" for i in range(4)] + ["position.R"]
                                       + ["yaw.Q[0]", "yaw.Q[1]", "yaw.R"])
    assert [k.value for k in knobs] == [1e7, 1e7, 1e6, 1e4, 1, 202500, 1125, 1]
    values = [3e6, 2e7, 5e5, 4e4, 2.0, 1e5, 3000.0, 0.5]
    new = apply_nominal(spec, [k.name for k in knobs], values)
    assert new["position"]["nominal"]["Q"] == values[:4] and new["position"]["nominal"]["R"] == 2.0
    assert new["yaw"]["nominal"]["Q"] == values[5:7] and new["yaw"]["nominal"]["R"] == 0.5

    design = load_design(_write(new, tmp_path / "lqr_moved.yaml"))
    old = load_design(JIANG / "lqr_output_ism.yaml")
    for channel, q, r in (("position", values[:4], values[4]), ("yaw", values[5:7], values[7])):
        ch = design.channel(channel)
        A, B, m = ch.system.A, ch.system.B, ch.system.m
        Q = np.kron(np.diag(q), np.eye(m))
        P = scipy.linalg.solve_continuous_are(A, B, Q, r * np.eye(m))
        K = -np.linalg.solve(r * np.eye(m), B.T @ P)
        np.testing.assert_allclose(ch.K, K, rtol=1e-8, atol=1e-8 * np.max(np.abs(K)))
        assert not np.allclose(ch.K, old.channel(channel).K)


def test_hinf_and_coinciding_poles_refused(work, tmp_path, capsys):
    """nominal.py: H-infinity is not supported, a clear ConfigError naming it, raised by
    build_problem before any loop is built; ``workbench tune --nominal`` on it exits 2 with
    one line and writes nothing. Two coinciding poles in the file are refused too."""
    with pytest.raises(ConfigError, match="'hinf' is not supported"):
        nominal_layout(_mapping("hinf_output_ism"))
    with pytest.raises(ConfigError, match="hinf"):
        build_problem(TuningSettings(design=str(JIANG / "hinf_output_ism.yaml"), study=str(work["study"]),
                                     nominal=True), cache_dir=work["cache"])
    out = tmp_path / "hinf"
    code = cli.main(["tune", str(JIANG / "hinf_output_ism.yaml"), "--study", str(work["study"]), "-o", str(out),
                     "--nominal", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "hinf" in err and not out.exists()

    spec = _mapping("pp_output_ism")
    spec["yaw"]["nominal"]["poles"] = [-15, -15]
    with pytest.raises(ConfigError, match="coincide"):
        nominal_layout(spec)


# ----------------------------------------------------------------------------- the order of the steps
def test_verify_rejects_before_any_simulation(work):
    """nominal.py, step 3: a candidate whose nominal fails verify (the paper's PP poles: the
    lateral phase margin, 35.9 deg < 45) is rejected at stage "verify", its failing checks
    named, without being simulated. Faster poles that pass verify are simulated (the counter
    counts), and a candidate with two coinciding poles is refused before anything (stage
    "nominal")."""
    problem = build_problem(TuningSettings(design=str(work["pp"]), study=str(work["study"]), nominal=True),
                            cache_dir=work["cache"])
    assert problem.names[-6:] == tuple(f"position.poles[{i}]" for i in range(4)) + ("yaw.poles[0]", "yaw.poles[1]")
    ev = problem.evaluate(problem.initial)
    assert ev["feasible"] is False and ev["stage"] == "verify" and ev["runs"] == []
    assert ev["constraints"]["verify loop/phase_margin[lat]"] > 0
    assert ev["constraints"]["position.reachability"] == 0.0  # the gains are admissible: verify decided
    assert problem.verified == 1 and problem.simulated == 0

    faster = problem.initial.copy()
    faster[11] = 60.0  # position poles (-1, -4, -15, -60): the margins pass
    ok = problem.evaluate(faster)
    assert ok["stage"] == "done" and ok["feasible"] is True, ok["constraints"]
    assert ok["nominal"]["position.poles[3]"] == 60.0
    assert problem.verified == 2 and problem.simulated == 1

    double = faster.copy()
    double[10] = 60.0 * (1 - 1e-3)
    bad = problem.evaluate(double)
    assert bad["stage"] == "nominal" and bad["constraints"]["position.poles.distinct"] > 0
    assert problem.verified == 2 and problem.simulated == 1


# ----------------------------------------------------------------------------- a whole run
def test_short_nominal_tune_is_certified(work):
    """nominal.py and output.py: a short tune of PP + output ISM (admissible gains, the
    paper's poles, which verify rejects) with ``nominal=True`` finds a design that passes the
    whole of verify; the file it writes has the tuned poles in place, says in its comment
    block that the nominal was tuned, and ``workbench verify`` passes it in the study."""
    settings = TuningSettings(design=str(work["pp"]), study=str(work["study"]), nominal=True, budget=11,
                              lower_factor=3.0, upper_factor=3.0)
    out = work["dir"] / "pp_nominal"
    outcome = tune_design(settings, out, workers=1, progress=False, cache_dir=work["cache"])
    assert outcome.initial_evaluation["stage"] == "verify"  # the file's own nominal is not certifiable
    assert outcome.ok, outcome.rejected
    path = outcome.files["design"]
    assert cli.main(["verify", str(path), "--study", str(work["study"])]) == 0

    names = list(outcome.names)
    tuned = dict(zip(names, outcome.best, strict=True))
    spec = yaml.safe_load(path.read_text(encoding="utf-8"))
    assert spec["position"]["nominal"]["poles"] == [-tuned[f"position.poles[{i}]"] for i in range(4)]
    assert spec["yaw"]["nominal"]["poles"] == [-tuned["yaw.poles[0]"], -tuned["yaw.poles[1]"]]
    assert spec["position"]["nominal"]["poles"] != [-1, -4, -15, -30]
    block = "\n".join(ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.startswith("#"))
    assert "The nominal was tuned too" in block and "position.poles[0] = " in block
    assert "verify in the study's scenario: PASS" in block
    design = load_design(path)
    eig = np.sort(np.linalg.eigvals(design.position.system.A + design.position.system.B @ design.position.K).real)
    np.testing.assert_allclose(eig, np.sort(np.repeat(spec["position"]["nominal"]["poles"], 3)), rtol=1e-9)


def test_a_periodic_loop_without_lti_margins_is_judged_as_verify_judges_it():
    """Source: verify's own verdicts (workbench.verification): a loop whose sensors read
    slower than the controller runs is periodic; verify judges it by the spectral radius of
    its monodromy matrix and states its LTI margins as not computed ("info", not a
    failure). The tuner's gate must then add no violation; only a loop that is not stable
    (its margins not computed for that reason) gets MARGINS_UNKNOWN, beside the failed
    sampled_stability's own shortfall."""
    from workbench.tuning.nominal import MARGINS_UNKNOWN, verify_violations
    from workbench.verification.checks import Check

    margins = Check("loop", "margins", float("nan"), "(not computed)", None)
    periodic = [Check("loop", "sampled_stability", 0.9991, "< 1", True), margins,
                Check("position", "hurwitz", -1.0, "< 0", True)]
    assert verify_violations(periodic) == {}
    unstable = [Check("loop", "sampled_stability", 1.02, "< 1", False), margins]
    got = verify_violations(unstable)
    assert got["verify loop/margins (not computed)"] == MARGINS_UNKNOWN
    assert got["verify loop/sampled_stability"] == pytest.approx(0.02)
    failing = [Check("loop", "sampled_stability", 0.99, "< 1", True), Check("loop", "phase_margin[lat]", 35.9, ">= 45", False)]
    assert verify_violations(failing) == {"verify loop/phase_margin[lat]": pytest.approx(9.1 / 45)}
