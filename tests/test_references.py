"""Tests of workbench.references and the whitelist parser workbench.expressions.

Sources: Eq. (39) of Jiang, Lin & Song (2019) (the figure-8 reference, Sec. 4.2);
docs/paper-notes.md#fact-reference-jump ("The reference Eq. (39) is continuous in position at t = 7 s,
but its velocity jumps by 10 * 4 pi / 23 ~ 5.46 m/s"); the reference-vector convention of
workbench.linearization (ref = [P_d, P_d', P_d'', P_d''', P_d'''', psi_d, psi_d', psi_d'']).
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
import sympy

from workbench.errors import ConfigError
from workbench.simulation.expressions import MAX_LENGTH, parse_expression
from workbench.model.linearization import REF_SIZE
from workbench.simulation.references import Reference, step
from workbench.simulation import figure_eight, from_expressions, hover

TWO_PI_23 = 2 * np.pi / 23
FOUR_PI_23 = 4 * np.pi / 23


def P(ref_rows: np.ndarray, k: int) -> np.ndarray:
    """The k-th position derivative from ref rows (..., 18)."""
    return ref_rows[..., 3 * k : 3 * k + 3]


def psi(ref_rows: np.ndarray, k: int) -> np.ndarray:
    return ref_rows[..., 15 + k]


def eq39(t: np.ndarray) -> np.ndarray:
    """Eq. (39) typed from the paper, in numpy: P_d(t), shape (len(t), 3)."""
    t = np.asarray(t, dtype=float)
    z = -7.0 * (1.0 - np.exp(-0.3 * t))
    x = np.where(t <= 7.0, 0.0, 20.0 * (1.0 - np.cos(2 * np.pi * (t - 7.0) / 23.0)))
    y = np.where(t <= 7.0, 0.0, 10.0 * np.sin(4 * np.pi * (t - 7.0) / 23.0))
    return np.stack([x, y, z], axis=-1)


def one_sided_limits(ref, t0: float, eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Left and right limits of ref at t0 by linear extrapolation from t0 -+ eps, 2 eps."""
    r = ref.evaluate(np.array([t0 - 2 * eps, t0 - eps, t0 + eps, t0 + 2 * eps]))
    left = 2 * r[1] - r[0]
    right = 2 * r[2] - r[3]
    return left, right


# --------------------------------------------------------------------------- Eq. (39)


def test_figure_eight_function_signature():
    ref = figure_eight()
    f = ref.function()
    assert isinstance(ref, Reference)
    assert f is ref.function()  # built once, cached
    assert f.name() == "reference"
    assert f.name_in() == ["t"] and f.name_out() == ["ref"]
    assert f.size_in(0) == (1, 1) and f.size_out(0) == (REF_SIZE, 1)
    assert f.is_a("SXFunction")


def test_figure_eight_equals_eq39_both_branches():
    """Eq. (39): t <= 7 take-off only; t > 7 figure-8; psi_d = 0 (t = 7 is the first branch)."""
    ts = np.array([0.0, 1.0, 3.3, 6.9, 7.0, 7.0 + 1e-6, 7.5, 10.0, 15.2, 19.0, 30.0, 53.0])
    r = figure_eight().evaluate(ts)
    np.testing.assert_allclose(P(r, 0), eq39(ts), rtol=1e-13, atol=1e-13)
    assert np.all(r[:, 15:] == 0.0)
    # the first branch: no horizontal motion at all until t = 7 s
    assert np.all(P(r[ts <= 7.0], k=1)[:, :2] == 0.0)


@pytest.mark.parametrize("smooth", [None, 1.0])
def test_derivatives_match_finite_differences(smooth):
    """Each entry P_d^(k) (k = 1..4), psi_d^(k) (k = 1, 2) is the derivative of the one below.

    Central differences with h = 1e-5 away from the switch (truncation ~ h^2/6 |P^(k+2)|
    and round-off ~ 1e-16 |P^(k-1)| / h are both < 1e-9 here).
    """
    ref = figure_eight(smooth=smooth)
    h = 1e-5
    ts = np.array([0.4, 3.0, 6.5, 7.3, 7.8, 9.0, 12.3, 20.0, 29.0])
    rc = ref.evaluate(ts)
    rp = ref.evaluate(ts + h)
    rm = ref.evaluate(ts - h)
    for k in range(1, 5):
        fd = (P(rp, k - 1) - P(rm, k - 1)) / (2 * h)
        np.testing.assert_allclose(P(rc, k), fd, rtol=1e-6, atol=1e-8, err_msg=f"order {k}")
    for k in range(1, 3):
        fd = (psi(rp, k - 1) - psi(rm, k - 1)) / (2 * h)
        np.testing.assert_allclose(psi(rc, k), fd, rtol=1e-6, atol=1e-8)


def test_literal_switch_position_continuous_velocity_jumps():
    """docs/paper-notes.md#fact-reference-jump: P_d continuous at t = 7 s, y_d' jumps by 10 * 4 pi / 23 ~ 5.46 m/s."""
    ref = figure_eight()
    left, right = one_sided_limits(ref, 7.0)
    at7 = ref.evaluate(7.0)
    np.testing.assert_allclose(P(right, 0), P(at7, 0), atol=1e-9)
    np.testing.assert_allclose(P(left, 0), P(at7, 0), atol=1e-9)
    jump = right - left
    assert jump[3 + 1] == pytest.approx(10 * FOUR_PI_23, abs=1e-7)
    assert 10 * FOUR_PI_23 == pytest.approx(5.4636, abs=1e-4)
    assert jump[3 + 0] == pytest.approx(0.0, abs=1e-7)  # x' = 20 w sin(0) = 0
    # higher derivatives jump too (x'' and y''' and x''''): the paper's "violent chattering"
    assert jump[6 + 0] == pytest.approx(20 * TWO_PI_23**2, abs=1e-6)
    assert jump[9 + 1] == pytest.approx(-10 * FOUR_PI_23**3, abs=1e-6)
    assert jump[12 + 0] == pytest.approx(-20 * TWO_PI_23**4, abs=1e-6)
    # z_d is the same smooth exponential on both sides
    np.testing.assert_allclose(jump[2::3][:5], 0.0, atol=1e-6)


@pytest.mark.parametrize("tau", [1.0, 2.5])
def test_smoothed_switch_is_c4(tau):
    """smooth=tau: all derivatives up to order 4 continuous at t = 7 and t = 7 + tau."""
    ref = figure_eight(smooth=tau)
    for knot in (7.0, 7.0 + tau):
        left, right = one_sided_limits(ref, knot)
        scale = np.maximum(1.0, np.abs(right))
        assert np.max(np.abs(right - left) / scale) < 1e-5, knot
    # the literal switch fails the same check
    left, right = one_sided_limits(figure_eight(), 7.0)
    assert np.max(np.abs(right - left)) > 1.0


def test_smoothed_switch_equals_eq39_outside_blend():
    tau = 1.0
    ref = figure_eight(smooth=tau)
    ts = np.array([0.0, 3.0, 7.0, 8.0, 8.5, 14.0, 30.0])
    exact = figure_eight().evaluate(ts)
    np.testing.assert_allclose(ref.evaluate(ts), exact, rtol=1e-12, atol=1e-12)
    # inside the blend it departs from Eq. (39) but stays between 0 and it (sigma in [0, 1])
    mid = ref.evaluate(7.5)
    lit = figure_eight().evaluate(7.5)
    assert 0.0 < P(mid, 0)[1] < P(lit, 0)[1]


def test_figure_eight_parameters_and_validation():
    ref = figure_eight(switch_time=2.0, period=10.0, x_amp=4.0, y_amp=3.0, climb=-1.0,
                       climb_rate=1.0)
    t = 4.5
    expected = [4 * (1 - np.cos(2 * np.pi * 2.5 / 10)), 3 * np.sin(4 * np.pi * 2.5 / 10),
                -(1 - np.exp(-t))]
    np.testing.assert_allclose(P(ref.evaluate(t), 0), expected, rtol=1e-13)
    for bad in ({"period": 0.0}, {"smooth": 0.0}, {"smooth": -1.0}, {"x_amp": float("nan")},
                {"switch_time": "7"}):
        with pytest.raises(ConfigError):
            figure_eight(**bad)


def test_evaluate_array_equals_scalar():
    ref = figure_eight(smooth=1.5)
    ts = np.linspace(0.0, 30.0, 61)
    rows = ref.evaluate(ts)
    assert rows.shape == (61, REF_SIZE)
    for t, row in zip(ts, rows):
        single = ref.evaluate(float(t))
        assert single.shape == (REF_SIZE,)
        np.testing.assert_array_equal(row, single)
    assert ref.evaluate(np.array([])).shape == (0, REF_SIZE)
    with pytest.raises(ConfigError):
        ref.evaluate(np.zeros((2, 2)))


# --------------------------------------------------------------------------- hover, step


def test_hover():
    r = hover((1.0, -2.0, -3.0), psi=0.4).evaluate(np.array([0.0, 5.0, 100.0]))
    np.testing.assert_array_equal(P(r, 0), np.tile([1.0, -2.0, -3.0], (3, 1)))
    np.testing.assert_array_equal(psi(r, 0), 0.4)
    assert np.all(r[:, 3:15] == 0.0) and np.all(r[:, 16:] == 0.0)
    np.testing.assert_array_equal(hover().evaluate(1.0), np.zeros(REF_SIZE))
    with pytest.raises(ConfigError):
        hover((0.0, 0.0))


def test_step():
    """Before for t < at, after for t >= at; all derivatives zero (documented)."""
    ref = step(2.0, (0.0, 0.0, 0.0), (1.0, 2.0, -3.0), psi=0.1)
    r = ref.evaluate(np.array([0.0, 1.999, 2.0, 2.001, 10.0]))
    np.testing.assert_array_equal(P(r, 0)[:2], 0.0)
    np.testing.assert_array_equal(P(r, 0)[2:], np.tile([1.0, 2.0, -3.0], (3, 1)))
    assert np.all(r[:, 3:15] == 0.0)
    np.testing.assert_array_equal(psi(r, 0), 0.1)


# --------------------------------------------------------------------------- expressions


def test_from_expressions_analytic_derivatives():
    ref = from_expressions("3*sin(t)", "2*cos(t/2)", "t**2 - exp(-t)", "0.1*t + sin(t)",
                           source="study.yaml", key="scenario.reference")
    ts = np.array([0.0, 0.7, 2.0, 5.5])
    r = ref.evaluate(ts)
    s, c = np.sin(ts), np.cos(ts)
    s2, c2 = np.sin(ts / 2), np.cos(ts / 2)
    e = np.exp(-ts)
    expected_x = [3 * s, 3 * c, -3 * s, -3 * c, 3 * s]
    expected_y = [2 * c2, -s2, -c2 / 2, s2 / 4, c2 / 8]
    expected_z = [ts**2 - e, 2 * ts + e, 2 - e, e, -e]
    for k in range(5):
        np.testing.assert_allclose(P(r, k)[:, 0], expected_x[k], atol=1e-13)
        np.testing.assert_allclose(P(r, k)[:, 1], expected_y[k], atol=1e-13)
        np.testing.assert_allclose(P(r, k)[:, 2], expected_z[k], atol=1e-13)
    np.testing.assert_allclose(psi(r, 0), 0.1 * ts + s, atol=1e-13)
    np.testing.assert_allclose(psi(r, 1), 0.1 + c, atol=1e-13)
    np.testing.assert_allclose(psi(r, 2), -s, atol=1e-13)


def test_from_expressions_every_whitelisted_function():
    text = ("sqrt(t + 1) + log(t + 2) + tanh(t) + abs(t - 1) + min(t, 2) + max(t, 3, 1)"
            " + step(t - 4) + tan(t/10) + exp(-t) + cos(t) + pi + e - +2**-1")

    def numpy_version(t):
        return (np.sqrt(t + 1) + np.log(t + 2) + np.tanh(t) + abs(t - 1) + min(t, 2)
                + max(t, 3, 1) + (1.0 if t > 4 else 0.0) + np.tan(t / 10) + np.exp(-t)
                + np.cos(t) + np.pi + np.e - 0.5)

    ref = from_expressions(text, 0, 1.5, "0")
    h = 1e-5
    for t in (0.5, 1.5, 2.5, 3.5, 4.5):
        r = ref.evaluate(t)
        assert r[0] == pytest.approx(numpy_version(t), rel=1e-13)
        fd = (numpy_version(t + h) - numpy_version(t - h)) / (2 * h)
        assert r[3] == pytest.approx(fd, rel=1e-6)
        assert r[1] == 0.0 and r[2] == 1.5
    # step(0) = 0, consistent with Eq. (39)'s "t <= 7" branch
    assert from_expressions("step(t - 7)", 0, 0).evaluate(7.0)[0] == 0.0
    # Eq. (39) written with step() equals figure_eight()
    ref39 = from_expressions("step(t - 7)*20*(1 - cos(2*pi*(t - 7)/23))",
                             "step(t - 7)*10*sin(4*pi*(t - 7)/23)",
                             "-7*(1 - exp(-0.3*t))", "0")
    ts = np.array([1.0, 7.0, 9.0, 20.0])
    np.testing.assert_allclose(ref39.evaluate(ts), figure_eight().evaluate(ts), atol=1e-12)


SOURCE = "studies/x.yaml"
KEY = "scenario.reference"

REJECTED = [
    ("__import__('os')", "__import__"),
    ("__import__('os').system('true')", "attribute"),
    ("t.__class__", "__class__"),
    ("open('x')", "open"),
    ("[1,2]", "list"),
    ("lambda: 1", "lambda"),
    ('"abc"', "string"),
    ("x + 1", "name 'x'"),
    ("T", "name 'T'"),
    ("sin", "must be called"),
    ("sin(t, t)", "argument"),
    ("sin(x=t)", "keyword"),
    ("sin(*t)", "starred"),
    ("t^2", "use **"),
    ("t % 2", "'%'"),
    ("~t", "'~'"),
    ("1 if t else 0", "conditional"),
    ("t < 2", "comparison"),
    ("t and 1", "boolean"),
    ("(t := 1)", "assignment"),
    ("[t for t in (1,)]", "comprehension"),
    ("{'a': t}", "dict"),
    ("t[0]", "subscript"),
    ("1j", "complex"),
    ("True", "boolean"),
    ("f'{t}'", "f-string"),
    ("1/0", "non-finite"),
    ("log(0)", "non-finite"),
    ("sqrt(-1)", "non-real"),
    ("9**9**9", "power"),
    ("10**400", "power"),
    ("1e400", "not finite"),
    ("exp(1000)*t", "not a finite real number"),
    ("sin(" * 50 + "t" + ")" * 50, "nesting"),
    ("t + " * 500 + "t", "too long"),
]


@pytest.mark.parametrize("text, fragment", REJECTED)
def test_whitelist_rejects(text, fragment):
    with pytest.raises(ConfigError) as info:
        from_expressions(text, "0", "0", "0", source=SOURCE, key=KEY)
    err = info.value
    assert err.file == SOURCE and err.key == f"{KEY}.x"
    message = str(err)
    assert message.startswith(f"{SOURCE}: {KEY}.x: ")
    assert fragment in message
    assert "allowed" in message


def test_whitelist_message_lists_what_is_allowed():
    with pytest.raises(ConfigError) as info:
        parse_expression("__import__('os')", source=SOURCE, key="scenario.reference.z")
    message = str(info.value)
    for word in ("'__import__'", "t, pi, e", "sin", "cos", "sqrt", "step", "**"):
        assert word in message


def test_too_long_expression():
    text = "1+" * 999 + "10"
    assert len(text) == 2000 > MAX_LENGTH
    with pytest.raises(ConfigError, match="too long.*2000 characters") as info:
        from_expressions("0", text, "0", "0", source=SOURCE, key=KEY)
    assert info.value.file == SOURCE and info.value.key == f"{KEY}.y"


def test_syntax_error_names_column_and_key():
    with pytest.raises(ConfigError) as info:
        from_expressions("0", "0", "0", "3*sin(t", source=SOURCE, key=KEY)
    assert info.value.key == f"{KEY}.psi"
    assert "syntax error" in str(info.value) and "column" in str(info.value)
    with pytest.raises(ConfigError, match="empty"):
        from_expressions("0", "  ", "0", "0")
    with pytest.raises(ConfigError, match="expected an expression"):
        from_expressions(["t"], "0", "0", "0")


def test_numbers_from_yaml_are_accepted():
    ref = from_expressions(1, 2.5, -3, 0)
    np.testing.assert_array_equal(P(ref.evaluate(0.0), 0), [1.0, 2.5, -3.0])
    with pytest.raises(ConfigError):
        from_expressions(True, 0, 0, 0)
    with pytest.raises(ConfigError):
        from_expressions(float("inf"), 0, 0, 0)


def test_sympify_and_eval_are_never_used(monkeypatch):
    """Security: user text never reaches eval/exec/compile/sympify/parse_expr.

    Statically, no such call (or import of sympy.parsing) is in the two modules; and at run
    time the public sympy entry points can be disabled without effect.
    """
    forbidden = {"eval", "exec", "compile", "sympify", "parse_expr", "__import__", "S"}
    root = Path(__file__).resolve().parents[1] / "workbench"
    for name in ("simulation/expressions.py", "simulation/references.py", "model/symbolic.py"):
        tree = ast.parse((root / name).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                f = node.func
                called = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
                assert called not in forbidden, f"{name}: call of {called}"
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                mod = getattr(node, "module", None) or ""
                names = [a.name for a in node.names]
                assert "parsing" not in mod and not any("parsing" in n for n in names)

    def refuse(*args, **kwargs):
        raise AssertionError("sympify/parse_expr called")

    from sympy.parsing import sympy_parser

    monkeypatch.setattr(sympy, "sympify", refuse)
    monkeypatch.setattr(sympy_parser, "parse_expr", refuse)
    ref = from_expressions("3*sin(t)", "t**2", "0", "0")
    assert ref.evaluate(1.0)[0] == pytest.approx(3 * np.sin(1.0))
