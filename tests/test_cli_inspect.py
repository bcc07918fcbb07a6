"""`workbench inspect` (issue: foundation, item 5) and its LaTeX export."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
import yaml

from tests.conftest import COUPLED_AIRFRAME, PAPER_AIRFRAME
from workbench.cli import main
from workbench.model import drift_expressions
from workbench.model import FeedbackLinearization
from workbench.model import HeliModel


def _eigenvalue_section(out: str) -> np.ndarray:
    """The eigenvalues printed under "hover Jacobian eigenvalues", parsed from that section
    alone (the parameter block above prints A's diagonal and Z_w too)."""
    lines = out.splitlines()
    starts = [i for i, ln in enumerate(lines) if ln.startswith("hover Jacobian eigenvalues")]
    assert len(starts) == 1, "no (or more than one) eigenvalue section"
    values = []
    for ln in lines[starts[0] + 1 :]:
        if not ln.strip():
            break
        m = re.fullmatch(r"\s*(\S+)\s+([+-]\S+)j", ln)
        assert m, f"not an eigenvalue line: {ln!r}"
        values.append(complex(float(m.group(1)), float(m.group(2))))
    return np.array(values)


def _hover_eigenvalues(path, flapping: bool) -> np.ndarray:
    """Independent: the hover Jacobian of Eqs. (1)-(11), (38) is block-triangular (P <- V <-
    Theta <- omega, nothing feeds back at hover, J^-1 (omega x J omega) is quadratic), so its
    eigenvalues are 8 zeros (P, u, v, Theta), Z_w (w), and those of the rotor block: A of
    Eq. (9) alone, or with flapping (38)
        [[A, B[:, lon], B[:, lat]], [0 -1 0 | -1/tau_f 0], [-1 0 0 | 0 -1/tau_f]],
    built with numpy from the YAML file read as plain data (not workbench.airframe)."""
    raw = yaml.safe_load(Path(path).read_text())
    A = np.array(raw["rotor"]["omega_coefficient"], dtype=float)
    B = np.array(raw["rotor"]["control_matrix"], dtype=float)
    if flapping:
        tau = raw["flapping"]["tau_f"]
        rotor = np.zeros((5, 5))
        rotor[:3, :3], rotor[:3, 3], rotor[:3, 4] = A, B[:, 1], B[:, 2]
        rotor[3, 1] = rotor[4, 0] = -1.0  # dbar_lon' = -q - ..., dbar_lat' = -p - ...
        rotor[3, 3] = rotor[4, 4] = -1.0 / tau
    else:
        rotor = A
    return np.concatenate([np.zeros(8), [raw["thrust"]["Z_w"]], np.linalg.eigvals(rotor)])


def _assert_printed(printed: np.ndarray, want: np.ndarray) -> None:
    """Printed with %.5g: each part within half a unit of its 5th significant digit."""
    key = lambda z: (round(z.real, 3), round(z.imag, 3))  # noqa: E731
    printed, want = sorted(printed, key=key), sorted(want, key=key)
    assert len(printed) == len(want)
    for got, ev in zip(printed, want):
        for g, w in ((got.real, ev.real), (got.imag, ev.imag)):
            tol = 0.5 * 10.0 ** (np.floor(np.log10(abs(w))) - 4) * 1.001 if abs(w) > 1e-9 else 1e-9
            assert abs(g - w) <= tol, (printed, want)


@pytest.mark.parametrize("path", [PAPER_AIRFRAME, COUPLED_AIRFRAME], ids=["jiang2019", "coupled"])
@pytest.mark.parametrize("flapping", [True, False], ids=["flapping", "no_flapping"])
def test_inspect_prints_the_hover_eigenvalues(capsys, path, flapping):
    """The eigenvalue section holds exactly the analytic hover eigenvalues (block-triangular
    Jacobian, :func:`_hover_eigenvalues`). Paper airframe without flapping: Table 1's
    -48.1757, -25.5048, -0.9808 and Z_w = -0.7615; with Eq. (38) the roll and pitch rotor
    pairs -29.088 +- 36.403j and -17.752 +- 28.886j."""
    assert main(["inspect", str(path)] + ([] if flapping else ["--no-flapping"])) == 0
    out = capsys.readouterr().out
    assert f"hover Jacobian eigenvalues ({'with' if flapping else 'without'} flapping" in out
    _assert_printed(_eigenvalue_section(out), _hover_eigenvalues(path, flapping))


def test_inspect_prints_trim_and_relative_degrees(capsys):
    """Hover trim T_m = m g = 8.2 x 9.8 = 80.36 N (Table 1); relative degrees (4, 4, 4, 2)
    of Sec. 2.1."""
    assert main(["inspect", str(PAPER_AIRFRAME)]) == 0
    out = capsys.readouterr().out
    assert "relative degrees (x, y, z, psi) = (4, 4, 4, 2)" in out
    assert "hover trim (T_m = m g = 80.36 N" in out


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
