"""Study files (workbench.study): schema, error messages, and running a study.

Sources: Jiang, Lin & Song (2019), Sec. 4 (the study: designs of Sec. 4.1, Eqs. 37-39,
Table 2); docs/paper-notes.md ("Where the paper is silent": 30 s at 1 ms, the wind seed;
"Facts that tests can rely on": the BSDO divergence after the t = 7 s jump);
the issue "Closed-loop simulation of the paper's study" (study schema, ConfigError naming
file and key, a diverged or failing design never stops the study).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbench.errors import ConfigError
from workbench.study import Study, load_study, run_study

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs" / "jiang2019"
STUDY = DESIGNS / "study.yaml"
TABLE2 = {"pp": 2.151, "pp_ism": 1.954, "pp_output_ism": 0.453, "hinf_ism": 3.114, "bsdo": 0.584}


def write_study(tmp_path: Path, data: dict, name: str = "study.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def minimal(**scenario) -> dict:
    """A one-design study in tmp_path referring to the repository's files."""
    return {
        "name": "t",
        "airframe": str(ROOT / "models" / "jiang2019.yaml"),
        "designs": [str(DESIGNS / "pp.yaml")],
        "scenario": {"duration": 1.0, "sample_time": 0.001} | scenario,
    }


def design_variant(tmp_path: Path, base: str, name: str, *replacements: tuple[str, str]) -> Path:
    text = (DESIGNS / f"{base}.yaml").read_text().replace(f"name: {base}\n", f"name: {name}\n")
    for old, new in replacements:
        assert old in text
        text = text.replace(old, new)
    p = tmp_path / f"{name}.yaml"
    p.write_text(text)
    return p


# ----------------------------------------------------------------------------- the paper's study
def test_paper_study_file():
    """designs/jiang2019/study.yaml: Sec. 4 settings, Table 2 values for comparison."""
    st = load_study(STUDY)
    assert isinstance(st, Study)
    assert {"pp", "pp_ism", "pp_output_ism", "hinf_ism", "first_order_output_ism", "bsdo"} <= set(st.design_names)
    assert st.published == TABLE2
    sc = st.scenario
    assert sc.duration == 30.0 and sc.sample_time == 0.001 and sc.flapping is True
    assert sc.uncertainty == "paper" and sc.wind.mean == (5.0, 5.0) and sc.wind.tau_c == 3.2
    assert sc.wind.sigma == pytest.approx(6.096) and sc.wind.rho == 0.5
    assert sc.reference.name == "figure_eight"
    assert st.window_start == 10.0


# ----------------------------------------------------------------------------- bad files
@pytest.mark.parametrize(
    ("mutate", "key", "words"),
    [
        (lambda d: d.update(designs=["no_such_design.yaml"]), "designs[0]", "not found"),
        (lambda d: d["scenario"].update(duration=-30.0), "scenario.duration", "positive"),
        (lambda d: d["scenario"].update(duration=1.0005), "scenario.duration", "whole number"),
        (lambda d: d["scenario"].update(sample_time=0.002), "designs[0]", "sample_time"),
        (lambda d: d["scenario"].update(reference={"type": "expressions", "x": "__import__('os')",
                                                   "y": "0", "z": "0"}),
         "scenario.reference.x", "__import__"),
        (lambda d: d["scenario"].update(reference={"type": "circle"}), "scenario.reference", "circle"),
        (lambda d: d["scenario"].update(wind={"discretisation": "pink"}), "scenario.wind.discretisation", "pink"),
        (lambda d: d["scenario"].update(disturbances={"uncertainty": "paper", "seed": -1}),
         "scenario.disturbances.seed", "greater"),
        (lambda d: d["scenario"].update(substeps=0), "scenario.substeps", "greater"),
        (lambda d: d["scenario"].update(flapping="yes"), "scenario.flapping", "bool"),
        (lambda d: d.update(published={"rms_position_error": {"nope": 1.0}}),
         "published.rms_position_error.nope", "nope"),
        (lambda d: d.update(airframe="missing.yaml"), "airframe", "missing.yaml"),
        (lambda d: d.update(extra=1), "extra", "unknown key"),
    ],
)
def test_bad_study_files_name_file_and_key(tmp_path, mutate, key, words):
    """Every bad study file is one ConfigError naming the file and the key path."""
    data = minimal()
    mutate(data)
    p = write_study(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_study(p)
    err = info.value
    assert err.file == str(p)
    assert err.key == key, str(err)
    assert words.lower() in str(err).lower()
    assert str(err).startswith(f"{p}: {key}: ")


def test_relative_design_paths_and_duplicate_names(tmp_path):
    """Design paths are relative to the study file; one name may appear once."""
    sub = tmp_path / "studies"
    sub.mkdir()
    data = minimal()
    data["designs"] = ["../d/pp.yaml"]
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "pp.yaml").write_text(
        (DESIGNS / "pp.yaml").read_text().replace("../../models/jiang2019.yaml", str(ROOT / "models" / "jiang2019.yaml")))
    st = load_study(write_study(sub, data))
    assert st.design_paths == (sub / "../d/pp.yaml",)
    data["designs"] = ["../d/pp.yaml", "../d/pp.yaml"]
    with pytest.raises(ConfigError, match="used twice") as info:
        load_study(write_study(sub, data))
    assert info.value.key == "designs[1]"


# ----------------------------------------------------------------------------- running
def test_run_study_reports_diverged_and_failed_designs(tmp_path):
    """A right-half-plane position pole diverges, a singular G B fails to build; the study goes on."""
    unstable = design_variant(tmp_path, "pp", "pp_unstable", ("poles: [-1, -4, -15, -30]", "poles: [3, -4, -15, -30]"))
    broken = design_variant(
        tmp_path, "pp_ism", "pp_ism_singular",
        ("  ism:\n    manifold: projection\n", "  ism:\n    manifold: {matrix: [" + ", ".join(
            ["[" + ", ".join(["0"] * 12) + "]"] * 3) + "]}\n"),
    )
    data = minimal(duration=5.0)
    data["designs"] = [str(unstable), str(broken), str(DESIGNS / "pp_output_ism.yaml")]
    data["published"] = {"source": "Table 2", "rms_position_error": {"pp_output_ism": 0.453}}
    calls = []
    res = run_study(load_study(write_study(tmp_path, data)), backend="vm",
                    progress=lambda i, n, name, stage: calls.append((i, n, name, stage)))
    assert [e.name for e in res] == ["pp_unstable", "pp_ism_singular", "pp_output_ism"]
    bad = res.entry("pp_unstable")
    assert bad.ok and bad.diverged and bad.metrics.diverged
    assert 0.1 < bad.result.divergence_time < 5.0 and bad.result.divergence_reason
    failed = res.entry("pp_ism_singular")
    assert not failed.ok and failed.error_stage == "design" and "singular" in failed.error
    good = res.entry("pp_output_ism")
    assert good.ok and not good.diverged and good.published_rms == 0.453
    assert good.verification is not None and good.metrics.rms_position_error < 1.0
    assert (2, 3, "pp_output_ism", "done") in calls and (1, 3, "pp_ism_singular", "failed") in calls
    table = res.table()
    assert table[0]["diverged"] is True and table[1]["error"] and table[2]["published_rms"] == 0.453
    assert "diverged at" in res.to_text() and "FAILED" in res.to_text()
    d = res.to_dict()
    assert d["designs"][2]["metrics"]["rms_position_error"] == good.metrics.rms_position_error


#: Designs of the paper study expected to diverge: name -> (time, s; words of the reason).
#: BSDO as printed drives its observers from e_P2, e_P4 and e_psi2, so the velocity jump of
#: Eq. (39) at t = 7 s (5.46 m/s) is an impulse of about 11 m/s^2 (docs/paper-notes.md,
#: "Facts that tests can rely on"); with wind seed 0 its controller's T_m falls below
#: 0.05 m g at t = 7.740 s (README). Every other design must survive the 30 s.
EXPECTED_DIVERGENCES = {"bsdo": (7.740, ("controller status 1", "T_m <= 0.05 m g"))}
#: One sample either side: the time is a sample t_k = k Ts of a threshold crossing, and
#: rounding-level perturbations of the wind do not move it (tests/pinned.py measures it).
DIVERGENCE_TIME_TOL = 1.5e-3


@pytest.fixture(scope="session")
def demo(tmp_path_factory):
    """The demo study, run once per test process (tests/pinned.py; shared with
    test_pinned and test_report)."""
    from tests.pinned import demo_study

    return demo_study(str(tmp_path_factory.getbasetemp() / "pinned_cache"))


@pytest.mark.slow
def test_paper_study_runs(demo):
    """The whole study of Sec. 4 (30 s, compiled): every design builds and runs, the ones
    that should survive do not diverge, and BSDO diverges where and why it is expected.

    Not a reproduction of Table 2 (docs/paper-notes.md: the literal model gives other
    numbers; tests/test_pinned.py pins them); it checks the ranking the paper's argument
    rests on: the output manifold beats the projection manifold on the same nominal gain
    (Theorem 2).
    """
    res = demo
    assert [e.name for e in res] == list(load_study(STUDY).design_names)
    assert all(e.ok and e.error is None for e in res), [e.error for e in res]
    for e in res:
        assert e.result.settings["seed"] == 0 and e.result.settings["n_steps"] == 30_000
        if e.name in EXPECTED_DIVERGENCES:
            t_div, words = EXPECTED_DIVERGENCES[e.name]
            assert e.diverged and e.metrics.diverged, e.name
            assert e.result.divergence_time == pytest.approx(t_div, abs=DIVERGENCE_TIME_TOL), e.name
            assert all(w in e.result.divergence_reason for w in words), e.result.divergence_reason
            # measured on the samples before the divergence only; none is in the t >= 10 s window
            assert e.metrics.samples == round(e.result.divergence_time / 0.001)
            assert math.isnan(e.metrics.rms_position_error_window)
            assert math.isfinite(e.metrics.rms_position_error)
        else:
            assert not e.diverged, f"{e.name} diverged: {e.result.divergence_reason}"
            assert e.result.divergence_time is None and e.metrics.samples == 30_001, e.name
            assert np.all(np.isfinite(e.result.x)), e.name
            # survived means tracked: the error stays far below the 100 m divergence bound
            assert e.metrics.max_position_error < 5.0, (e.name, e.metrics.max_position_error)
    rms = {e.name: e.metrics.rms_position_error for e in res}
    assert rms["pp_output_ism"] < rms["pp_ism"] and rms["pp_output_ism"] < rms["pp"]
