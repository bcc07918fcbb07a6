"""`workbench inspect` (issue: foundation, item 5) and its LaTeX export."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from tests.conftest import COUPLED_AIRFRAME, PAPER_AIRFRAME
from workbench.cli import main
from workbench.latex import drift_expressions
from workbench.linearization import FeedbackLinearization
from workbench.model import HeliModel


def test_inspect_prints_trim_eigenvalues_and_relative_degrees(capsys):
    assert main(["inspect", str(PAPER_AIRFRAME)]) == 0
    out = capsys.readouterr().out
    assert "relative degrees (x, y, z, psi) = (4, 4, 4, 2)" in out
    assert "hover trim (T_m = m g = 80.36 N" in out
    # Table 1 rate damping appears among the hover eigenvalues (no flapping: exactly A's diagonal)
    assert "-0.9808" in out


def test_inspect_without_flapping_shows_rotor_damping(capsys):
    """Without Eq. (38) the hover Jacobian has the diagonal of Table 1's omega coefficient
    and Z_w among its eigenvalues (analytic: block-triangular at hover)."""
    assert main(["inspect", str(PAPER_AIRFRAME), "--no-flapping"]) == 0
    out = capsys.readouterr().out
    for ev in ("-48.176", "-25.505", "-0.9808", "-0.7615"):
        assert ev in out


def test_inspect_bad_file_is_one_line_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass: [1, 2\n")
    assert main(["inspect", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.yaml" in err and "Traceback" not in err
    assert main(["inspect", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml" in capsys.readouterr().err


def test_latex_file_is_written(tmp_path, capsys):
    out = tmp_path / "drift.tex"
    assert main(["inspect", str(COUPLED_AIRFRAME), "--latex", str(out)]) == 0
    text = out.read_text()
    assert r"\begin{document}" in text and "f_{Pe,x}" in text and r"f_{\psi e}" in text


def test_latex_expressions_are_the_derived_drift(jiang_airframe):
    """The sympy expressions behind the LaTeX equal the CasADi drift (random states)."""
    fl = FeedbackLinearization(HeliModel(jiang_airframe, flapping=False))
    f_P, f_psi = drift_expressions(fl)
    syms = sorted((f_P.free_symbols | f_psi.free_symbols), key=lambda s: s.name)
    by_name = {s.name: s for s in syms}
    xi_names = ["x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r", "T_m", r"\dot{T}_m"]
    rng = np.random.default_rng(11)
    for _ in range(3):
        xi = fl.random_extended_state(rng)
        ref = np.zeros(18)
        ref[12:15] = rng.normal(size=3)
        ref[17] = rng.normal()
        values = {by_name[n]: xi[i] for i, n in enumerate(xi_names) if n in by_name}
        for k, a in enumerate("xyz"):
            values[sp.Symbol(f"{a}_d^{{(4)}}")] = ref[12 + k]
        values[sp.Symbol(r"\ddot{\psi}_d")] = ref[17]
        S = {}
        for a in ("phi", "theta", "psi"):
            S[sp.Symbol(f"S_{a}")] = np.sin(values.get(by_name.get(a), xi[xi_names.index(a)]))
            S[sp.Symbol(f"C_{a}")] = np.cos(values.get(by_name.get(a), xi[xi_names.index(a)]))
        values.update(S)
        got_P = np.array([float(e.xreplace(values)) for e in f_P])
        got_psi = float(f_psi.xreplace(values))
        want_P, want_psi = (np.asarray(a).ravel() for a in fl.drift(xi, ref))
        np.testing.assert_allclose(got_P, want_P, rtol=1e-9, atol=1e-9)
        assert got_psi == pytest.approx(want_psi[0], rel=1e-9, abs=1e-9)
