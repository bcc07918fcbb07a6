"""The Python API a notebook user expects: short reprs, HTML tables, data frames, closed loops.

Source: the architecture issue, item "The Python API that a notebook user expects"; the
numbers are those of Jiang, Lin & Song (2019): the pole-placement gain of Sec. 4.1.1
(eigenvalues -1, -4, -15, -30 per axis, K_Pe = -[1800 I, 2430 I, 679 I, 50 I]), the ideal
sliding motion of Eqs. (24)-(26) and Theorem 2 (zero steady output under a constant
disturbance with the output manifold G = C (A + B K)^-1 of Eq. 27, and 679/1800 = 0.3772 in
2-norm with the projection manifold G = B^T). The units are those of workbench/signals.py.
"""

from __future__ import annotations

import doctest
import math
from pathlib import Path

import control
import numpy as np
import pytest

import workbench as wb
from workbench import signals as sig
from workbench.campaign import ROW_FIELDS, CampaignResult
from workbench.design import ChannelDesign, Design, DesignSpec, design_from_spec
from workbench.design.ism import theorem2_residual
from workbench.simulation import Metrics, SimResult
from workbench.study import StudyEntry, StudyResult
from workbench.verification import Verification


ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs" / "jiang2019"
#: K_Pe of Sec. 4.1.1 per axis (u = K e), from the poles -1, -4, -15, -30.
K_PP = -np.array([1800.0, 2430.0, 679.0, 50.0])


@pytest.fixture(scope="module")
def designs() -> dict[str, Design]:
    return {n: wb.load_design(DESIGNS / f"{n}.yaml") for n in ("pp", "pp_ism", "pp_output_ism", "bsdo")}


@pytest.fixture(scope="module")
def result(designs) -> SimResult:
    # the virtual-machine backend: no C compiler needed, 1 s of flight in about 0.1 s
    return wb.simulate(designs["pp_output_ism"], wb.Scenario(duration=1.0), backend="vm")


@pytest.fixture(scope="module")
def study_result(designs, result) -> StudyResult:
    study = wb.load_study(DESIGNS / "study.yaml")
    design = designs["pp_output_ism"]
    ok = StudyEntry(2, "pp_output_ism", DESIGNS / "pp_output_ism.yaml", design=design,
                    verification=wb.verify(design), result=result, metrics=wb.compute_metrics(result),
                    published_rms=0.453)
    failed = StudyEntry(0, "broken", DESIGNS / "broken.yaml", error="ConfigError: expected <K>", error_stage="design")
    return StudyResult(study=study, entries=(ok, failed))


# ------------------------------------------------------------------------------ reprs
def test_design_repr_is_the_one_line_of_the_package_docstring(designs):
    """The docstring of ``workbench`` shows the repr of pp_output_ism; they agree, and it is
    one line under 300 characters (a dataclass repr with arrays is 12 kB)."""
    text = repr(designs["pp_output_ism"])
    assert text == ("Design('pp_output_ism', airframe='jiang2019', Ts=0.001, "
                    "position=pole_placement + output ISM (second_order), "
                    "yaw=pole_placement + output ISM (second_order))")
    assert text in wb.__doc__.splitlines()
    for d in designs.values():
        assert "\n" not in repr(d) and len(repr(d)) < 300


def test_design_repr_names_the_method_manifold_and_law(designs):
    """Derived from the design: pp (Sec. 4.1.1) is pole placement alone, pp_ism (Sec. 4.1.2)
    the projection manifold, bsdo (Sec. 4.1.6) backstepping; an explicit K reads as such."""
    assert repr(designs["pp"]).endswith("position=pole_placement, yaw=pole_placement)")
    assert "position=pole_placement + projection ISM (second_order)" in repr(designs["pp_ism"])
    assert repr(designs["bsdo"]).endswith("position=backstepping, yaw=backstepping)")
    assert repr(designs["pp_ism"].position) == (
        "ChannelDesign('position_error', pole_placement + projection ISM (second_order), n=12, m=3)")
    assert "position=explicit gain, yaw=" in repr(_explicit_gain_design(designs["pp"]))


def _explicit_gain_design(pp: Design) -> Design:
    spec = DesignSpec.model_validate({
        "name": "explicit", "airframe": pp.spec.airframe, "sample_time": 0.001,
        "position": {"nominal": {"method": "gain", "K": K_PP.tolist()}},
        "yaw": {"nominal": {"method": "pole_placement", "poles": [-15, -30]}},
    })
    return design_from_spec(spec, pp.airframe)


def test_short_reprs_of_verification_result_and_metrics(designs, result):
    """Verification: the verdict and counts (pp passes its 4 checks; pp_output_ism with
    alpha = beta = 2 is on the edge of Theorem 1, so its 2 reachability checks fail);
    SimResult: design, N, Ts, divergence; Metrics: the main numbers."""
    assert repr(wb.verify(designs["pp"])) == "Verification('pp', Ts=0.001, FAILED: 17 checks, 14 pass, 3 FAIL)"
    assert repr(wb.verify(designs["pp_output_ism"])) == (
        "Verification('pp_output_ism', Ts=0.001, FAILED: 23 checks, 18 pass, 5 FAIL)")
    assert repr(result) == "SimResult('pp_output_ism', N=1000 samples, Ts=0.001, t=0..1 s, not diverged)"
    m = wb.compute_metrics(result)
    text = repr(m)
    assert text.startswith(f"Metrics('pp_output_ism', rms={m.rms_position_error:.4g} m, ")
    assert f"max={m.max_position_error:.4g} m" in text and text.endswith("samples=1001, not diverged)")
    assert all(len(repr(o)) < 300 for o in (m, result))


def test_short_reprs_of_study_and_campaign(study_result):
    """StudyResult counts ok / diverged / failed entries; each StudyEntry says its status."""
    assert repr(study_result) == "StudyResult('jiang2019_table2', 2 designs: 1 ok, 0 diverged, 1 failed)"
    ok, failed = study_result.entries
    assert repr(ok).startswith(f"StudyEntry(2, 'pp_output_ism', rms={ok.metrics.rms_position_error:.4g} m, ")
    assert repr(failed) == "StudyEntry(0, 'broken', FAILED (design): ConfigError: expected <K>)"
    rows = ({"sample": 0, "design": "pp", "rms_position_error": 0.5, "diverged": False},
            {"sample": 0, "design": "bsdo", "rms_position_error": None, "diverged": True})
    campaign = CampaignResult(study_result.study, seed=3, samples=1, rows=rows, directory=Path("out"))
    assert repr(campaign) == ("CampaignResult('jiang2019_table2', 1 samples x 8 designs, seed 3, 2 rows, "
                              "1 diverged or failed)")


def test_campaign_dataframe_is_its_rows(study_result):
    """The rows of a campaign, with the columns of samples.csv (campaign/rows.py ROW_FIELDS)."""
    rows = ({"sample": 0, "design": "pp", "rms_position_error": 0.5, "diverged": False},
            {"sample": 0, "design": "bsdo", "rms_position_error": None, "diverged": True})
    campaign = CampaignResult(study_result.study, seed=3, samples=1, rows=rows, directory=Path("out"))
    df = campaign.to_dataframe()
    assert list(df.columns) == list(ROW_FIELDS) and list(df["design"]) == ["pp", "bsdo"]
    assert df["rms_position_error"].iloc[0] == 0.5 and math.isnan(df["rms_position_error"].iloc[1])


def test_reprs_keep_equality_and_fields():
    """``repr=False`` only: the fields and the equality of the dataclasses are unchanged."""
    assert Verification("a", 0.001) == Verification("a", 0.001)
    assert "K" in ChannelDesign.__dataclass_fields__ and ChannelDesign.__dataclass_params__.eq
    assert Metrics.__dataclass_params__.eq and not SimResult.__dataclass_params__.eq


# ------------------------------------------------------------------------------ HTML
def test_html_of_verification_is_its_checks_table(designs):
    """One row per check with value, threshold and verdict; text is escaped ("< 0")."""
    v = wb.verify(designs["pp_output_ism"])
    page = v._repr_html_()
    assert page.count("<tr>") == len(v.checks) + 1
    c = v.check("position", "reachability")
    assert f"<td>{c.value:.4g}</td><td>&gt; 0</td><td><b>FAIL</b></td>" in page
    assert "<td>&lt; 0</td>" in page and "<td>< 0</td>" not in page


def test_html_of_design_result_and_study(designs, result, study_result):
    """The design's table gives eig(A + B K) (Sec. 4.1.1); the result's, its metrics; the
    study's, one row per design, escaped."""
    page = designs["pp"]._repr_html_()
    assert "<td>position</td><td>pole_placement</td><td>12 x 3</td><td>-30, -30, -30, -15, -15, -15, -4, -4, -4, -1, -1, -1</td>" in page
    page = result._repr_html_()
    assert f"<th>rms_position_error [m]</th><td>{wb.compute_metrics(result).rms_position_error:.4g}</td>" in page
    page = study_result._repr_html_()
    assert page.count("<tr>") == 3 and "<td>pp_output_ism</td><td>0.453</td>" in page
    assert "ConfigError: expected &lt;K&gt;" in page and "<K>" not in page


# ------------------------------------------------------------------------------ frames
def test_simresult_dataframe_units_from_signals_and_values_from_the_arrays(result):
    """Columns "name [unit]" with the units of the layouts in signals.py; values equal the
    arrays of the SimResult; per-step columns are NaN in the last row."""
    df = result.to_dataframe()
    n1 = result.t.size
    assert df.shape[0] == n1 and df.index.name == "t [s]"
    np.testing.assert_array_equal(df.index.to_numpy(), result.t)
    for layout, prefix, data in ((sig.STATE, "", result.x), (sig.REFERENCE, "", result.ref),
                                 (sig.COMMAND, "u_", result.u), (sig.WIND, "", result.wind)):
        for i, (name, unit) in enumerate(zip(layout.names, layout.units)):
            col = df[f"{prefix}{name} [{unit}]"].to_numpy()
            np.testing.assert_array_equal(col[: data.shape[0]], data[:, i])
            assert data.shape[0] == n1 or math.isnan(col[-1])
    assert "phi [rad]" in df and "u_col [rad]" in df and "ref_x [m]" in df and "ref_ddpsi [rad/s^2]" in df
    # aux: e_Pk is the (k-1)-th derivative of the position error (Eq. 12); u_P the 4th (Eq. 29)
    for name, unit in (("e_P1x", "m"), ("e_P2y", "m/s"), ("e_P4z", "m/s^3"), ("e_psi2", "rad/s"),
                       ("u_P[x]", "m/s^4"), ("u_psi", "rad/s^2"), ("s_P[0]", "-")):
        col = df[f"{name} [{unit}]"].to_numpy()
        np.testing.assert_array_equal(col[:-1], result.aux[:, result.aux_names.index(name)])
    np.testing.assert_array_equal(df["ctrl_T_m [N]"].to_numpy(), result.controller_state[:, 0])
    # e_P1 is P - P_d (Eq. 12), so the frame is consistent with itself
    np.testing.assert_allclose(df["e_P1z [m]"].iloc[:-1], (df["z [m]"] - df["ref_z [m]"]).iloc[:-1], atol=1e-12)


def test_metrics_and_study_dataframes(result, study_result):
    """Metrics: one row, named with units; StudyResult: one row per design with its metrics."""
    m = wb.compute_metrics(result)
    df = m.to_dataframe()
    assert df.shape[0] == 1 and df.index[0] == "pp_output_ism"
    assert df.loc["pp_output_ism", "rms_position_error [m]"] == m.rms_position_error
    assert df.loc["pp_output_ism", "rms_position_error_z [m]"] == m.rms_position_error_axes[2]
    assert df.loc["pp_output_ism", "chattering_ped [rad]"] == m.chattering[3]
    sdf = study_result.to_dataframe()
    assert list(sdf.index) == ["pp_output_ism", "broken"] and sdf.index.name == "design"
    assert sdf.loc["pp_output_ism", "rms_position_error [m]"] == m.rms_position_error
    assert sdf.loc["pp_output_ism", "published_rms [m]"] == 0.453
    assert math.isnan(sdf.loc["broken", "rms_position_error [m]"])


# ------------------------------------------------------------------------------ closed loops
def test_closed_loop_of_pp_has_the_poles_of_sec_4_1_1(designs):
    """x' = (A + B K) x + B_d d, y = C x with K_Pe = -[1800 I, 2430 I, 679 I, 50 I]: the
    eigenvalues -1, -4, -15, -30 per axis; named states, disturbances and outputs."""
    cl = designs["pp"].closed_loop("position")
    sys = designs["pp"].systems.position
    K = np.kron(K_PP.reshape(1, 4), np.eye(3))
    np.testing.assert_allclose(cl.A, sys.A + sys.B @ K, atol=1e-8)
    np.testing.assert_array_equal(cl.B, sys.Bd)
    np.testing.assert_allclose(np.sort(control.poles(cl).real), np.repeat([-30.0, -15.0, -4.0, -1.0], 3), atol=1e-6)
    assert cl.input_labels == ["Delta_F[x]", "Delta_F[y]", "Delta_F[z]", "M_p[x]", "M_p[y]", "M_p[z]"]
    assert cl.output_labels == ["e_P1x", "e_P1y", "e_P1z"] and cl.state_labels[-1] == "e_P4z"
    yaw = designs["pp"].closed_loop("yaw")
    np.testing.assert_allclose(np.sort(control.poles(yaw).real), [-30.0, -15.0], atol=1e-8)
    assert yaw.input_labels == ["M_psi"] and yaw.output_labels == ["e_psi1"]
    explicit = _explicit_gain_design(designs["pp"]).closed_loop("position")
    np.testing.assert_allclose(explicit.A, cl.A, atol=1e-8)


def test_sliding_closed_loop_of_the_output_manifold_rejects_constant_d(designs):
    """Theorem 2: with G = C (A + B K)^-1 (Eq. 27) the ideal sliding motion (Eq. 26) has zero
    DC gain from d to y (~1e-16); the nominal loop of the same design does not (0.377)."""
    d = designs["pp_output_ism"]
    sliding = np.atleast_2d(control.dcgain(d.closed_loop("position", sliding=True)))
    assert sliding.shape == (3, 6) and np.linalg.norm(sliding, 2) < 1e-12
    assert abs(float(control.dcgain(d.closed_loop("yaw", sliding=True)))) < 1e-12
    nominal = np.linalg.norm(control.dcgain(d.closed_loop("position")), 2)
    assert nominal == pytest.approx(0.3772, abs=1e-3)


def test_sliding_closed_loop_of_the_projection_manifold_keeps_a_residual(designs):
    """G = B^T (Sec. 4.1.2): the unmatched Delta_F passes, DC gain 679/1800 = 0.3772 in 2-norm,
    the residual of Theorem 2 computed independently by ``theorem2_residual``; B of the loop is
    (I - B (G B)^-1 G) B_d (Eq. 26), which removes the matched M_p."""
    d = designs["pp_ism"]
    cl = d.closed_loop("position", sliding=True)
    gain = np.linalg.norm(control.dcgain(cl), 2)
    assert gain == pytest.approx(679 / 1800, rel=1e-9)
    ch = d.position
    assert gain == pytest.approx(theorem2_residual(ch.system, ch.K, ch.G, 2), rel=1e-9)
    np.testing.assert_allclose(cl.B[:, 3:], 0, atol=1e-12)  # M_p is matched (Remark 1)
    np.testing.assert_allclose(cl.B[:, :3], ch.system.Bd[:, :3], atol=1e-12)


def test_closed_loop_refuses_what_has_none(designs):
    """BSDO (Sec. 4.1.6) is a dynamic law: no A + B K; sliding=True needs ISM."""
    with pytest.raises(wb.DesignError, match="backstepping.*no linear closed loop"):
        designs["bsdo"].closed_loop("position")
    with pytest.raises(wb.DesignError, match="sliding=True needs an ISM channel"):
        designs["pp"].closed_loop("yaw", sliding=True)
    with pytest.raises(wb.ConfigError, match="channel"):
        designs["pp"].closed_loop("roll")


# ------------------------------------------------------------------------------ doctest
def test_the_package_docstring_runs(monkeypatch):
    """The example of ``workbench/__init__.py`` (load pp_output_ism, verify, simulate 1 s)."""
    assert Path(wb.__file__).resolve().parent == ROOT / "workbench"  # this checkout's package
    monkeypatch.chdir(ROOT)
    res = doctest.testmod(wb, optionflags=doctest.ELLIPSIS)
    assert res.failed == 0 and res.attempted >= 4
