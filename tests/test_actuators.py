"""Tests of workbench.model.actuators and the airframe's ``actuators:`` section.

Sources cited in the docstrings:

* "first-order servo" -- the rate-limited first-order servo d' = clip((u - d)/tau, -R, R): its
  step response from rest, solved by hand (a ramp at R until t1 = (A - R tau)/R, then
  d = A - R tau exp(-(t - t1)/tau), continuous in value and slope at t1);
* "second-order servo" -- d'' = wn^2 (u - d) - 2 zeta wn d', whose underdamped step response is
  the textbook d = A (1 - exp(-zeta wn t) (cos(wd t) + zeta / sqrt(1 - zeta^2) sin(wd t))),
  wd = wn sqrt(1 - zeta^2) (e.g. Ogata, Modern Control Engineering, Sec. 5-3);
* "invariance" -- with the rate limit, r' = 2 zeta wn (c - r) with |c| <= R, so r' < 0 where
  r > R: |r| <= R is invariant from rest (module docstring of workbench/model/actuators.py);
* "spec" -- the API of workbench/model/actuators.py and the ``actuators`` rows of
  docs/files.md#airframe-file (schema rules, key paths in errors);
* "Table 1" -- Table 1 of Jiang, Lin & Song (2019), models/jiang2019.yaml.

Every test was checked with a planted bug: the docstring says what was planted and what the
test gave; the code was then restored.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

from workbench import signals as sig
from workbench.errors import ConfigError
from workbench.model import (ActuatorModel, FeedbackLinearization, HeliModel, ServoChannel, airframe_from_dict,
                             load_airframe)

ROOT = Path(__file__).resolve().parents[1]
JIANG = ROOT / "models" / "jiang2019.yaml"
SERVOS = ROOT / "models" / "jiang2019_servos.yaml"


def _model(**channels) -> ActuatorModel:
    """An ActuatorModel with the given channels (keyword per command) and ideal others."""
    return ActuatorModel(tuple(ServoChannel(c, **channels.get(c, {})) for c in sig.COMMAND.names))


def _rk4(model: ActuatorModel, u: np.ndarray, t_end: float, dt: float, z0=None) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-step RK4 of ``model.derivative`` (numpy, a casadi.Function per evaluation) for a held u."""
    z = ca.SX.sym("z", model.n_state)
    uu = ca.SX.sym("u", 4)
    f = ca.Function("f", [z, uu], [model.derivative(z, uu)])
    rhs = lambda x: np.asarray(f(x, u)).ravel()  # noqa: E731
    n = int(round(t_end / dt))
    x = np.zeros(model.n_state) if z0 is None else np.asarray(z0, dtype=float)
    out = np.empty((n + 1, model.n_state))
    out[0] = x
    for k in range(n):
        k1 = rhs(x)
        k2 = rhs(x + dt / 2 * k1)
        k3 = rhs(x + dt / 2 * k2)
        k4 = rhs(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[k + 1] = x
    return np.arange(n + 1) * dt, out


# --------------------------------------------------------------------------- dynamics


def test_first_order_rate_limited_step_matches_the_analytic_response():
    """Source: first-order servo. tau = 0.03 s, R = 5 rad/s, step A = 0.8123 rad from 0
    (A > R tau, so it ramps until t1 = 0.13246 s, between two grid points). RK4 at dt = 1e-4 s
    over 0.5 s against the analytic curve: tolerance 1e-7 rad, measured 2.2e-8 rad (the kink at
    t1 inside a step limits RK4 there; with t1 on the grid the error is 7e-14).
    Planted: the clip bound R replaced by 2 R -> error 0.30 rad, failed; the (u - d) / tau term
    replaced by (u - d) * tau -> error 0.80 rad, failed."""
    tau, R, A = 0.03, 5.0, 0.8123
    model = _model(col={"time_constant": tau, "rate_limit": R})
    t, z = _rk4(model, np.array([A, 0, 0, 0]), 0.5, 1e-4)
    t1 = (A - R * tau) / R
    exact = np.where(t <= t1, R * t, A - R * tau * np.exp(-(t - t1) / tau))
    err = np.max(np.abs(z[:, 0] - exact))
    assert err < 1e-7, err
    # both pieces are exercised: the ramp, and the exponential tail
    assert np.mean(t <= t1) > 0.2 and np.mean(t > t1) > 0.2


def test_second_order_servo_without_rate_limit_matches_the_underdamped_step():
    """Source: second-order servo. wn = 40 rad/s, zeta = 0.3, A = 0.2 rad, RK4 at dt = 1e-4 s
    over 0.6 s: tolerance 1e-9 rad on the position and 1e-7 rad/s on the rate; measured
    5.5e-13 rad and 2.0e-11 rad/s. Planted: the rate feedback 2 zeta wn replaced by zeta wn ->
    error 0.051 rad, failed."""
    wn, zeta, A = 40.0, 0.3, 0.2
    model = _model(lon={"natural_frequency": wn, "damping": zeta})
    t, z = _rk4(model, np.array([0, A, 0, 0]), 0.6, 1e-4)
    wd = wn * math.sqrt(1 - zeta**2)
    decay = np.exp(-zeta * wn * t)
    exact = A * (1 - decay * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)))
    exact_rate = A * wn / math.sqrt(1 - zeta**2) * decay * np.sin(wd * t)
    assert np.max(np.abs(z[:, 0] - exact)) < 1e-9
    assert np.max(np.abs(z[:, 1] - exact_rate)) < 1e-7


def test_second_order_rate_limit_bounds_the_rate():
    """Source: invariance (|r| <= R from rest, with no overshoot in continuous time). wn = 40,
    zeta = 0.7, R = 3 rad/s, steps of 0.6, -1.2, 0.7, 0.5 rad (the unlimited servo peaks at
    11.0 rad/s on the first), RK4 at dt = 1e-4 s, 0.8 s each: measured max |r| - R = -1.5e-9
    rad/s (r approaches R from below, never above), tolerance + 1e-9 rad/s; the limit is
    active (max |r| > 0.999 R) and each step settles to 1e-4 rad (measured 7e-7).
    Planted: the clip removed from the second-order servo -> max |r| = 22.0 rad/s (on the
    -1.2 rad step), failed."""
    wn, zeta, R = 40.0, 0.7, 3.0
    model = _model(lat={"natural_frequency": wn, "damping": zeta, "rate_limit": R})
    peak = 0.0
    z0 = np.zeros(2)
    for target in (0.6, -0.6, 0.1, 0.6):
        t, z = _rk4(model, np.array([0, 0, target, 0]), 0.8, 1e-4, z0=z0)
        peak = max(peak, float(np.max(np.abs(z[:, 1]))))
        assert abs(z[-1, 0] - target) < 1e-4
        z0 = z[-1]
    assert R * 0.999 < peak <= R + 1e-9, peak - R
    assert model.rate_limits[2] == R


def test_quantize_rounds_half_up_and_leaves_other_channels_alone():
    """Source: spec, q floor(u / q + 1/2). On q = 0.25 (halves exact in binary): every half
    goes up (-0.125 -> 0, 0.125 -> 0.25, 0.375 -> 0.5), |Q(u) - u| <= q/2 on a grid of
    q = 1e-3, SX and MX alike; channels without a step are the identity (exact).
    Planted: floor(u / q) without the + 1/2 -> -1.875 gave -2.0 (not -1.75), failed; the step
    applied to every channel -> the identity check failed (-0.75 for -0.7)."""
    model = _model(col={"quantization": 0.25}, ped={"quantization": 1e-3})
    halves = (np.arange(-8, 8) + 0.5) * 0.25
    grid = np.linspace(-0.7, 0.7, 1401) + 1e-5 * np.sin(np.arange(1401))
    for sym in (ca.SX, ca.MX):
        u = sym.sym("u", 4)
        f = ca.Function("q", [u], [model.quantize(u)])
        for h, g in zip(halves, grid[: len(halves)]):
            out = np.asarray(f([h, g, -g, g])).ravel()
            assert out[0] == 0.25 * (math.floor(h / 0.25) + 1)  # round half up
            assert out[1] == g and out[2] == -g                   # no step: identity
        qs = np.asarray(f.map(len(grid))(np.vstack([grid, grid, grid, grid]))).T
        assert np.all(np.abs(qs[:, 3] - grid) <= 0.5e-3 + 1e-15)
        np.testing.assert_allclose(qs[:, 3] / 1e-3, np.round(qs[:, 3] / 1e-3), atol=1e-9)
        np.testing.assert_array_equal(qs[:, 1], grid)
    assert float(model.quantize([-0.125, 0, 0, 0])[0]) == 0.0
    assert float(model.quantize([0.125, 0, 0, 0])[0]) == 0.25


def test_mixed_model_states_output_and_initial_state():
    """Source: spec (state order and names, output, initial_state; rates 0; inf / nan where a
    channel has no limit / dynamics). col first order, lon second order, lat ideal, ped second
    order with a rate limit. Planted: output returned the rate of a second-order servo ->
    arrays not equal, failed; initial_state put u_trim into the rates -> arrays not equal, failed."""
    model = _model(col={"time_constant": 0.02, "rate_limit": 4.0},
                   lon={"natural_frequency": 30.0, "damping": 0.8},
                   ped={"natural_frequency": 50.0, "damping": 0.6, "rate_limit": 6.0, "quantization": 1e-3})
    assert model.n_state == 5 and not model.is_ideal
    assert model.state_names == ("servo_col", "servo_lon", "servo_lon_rate", "servo_ped", "servo_ped_rate")
    assert model.state_units == ("rad", "rad", "rad/s", "rad", "rad/s")
    assert [c.order for c in model.channels] == [1, 2, 0, 2]
    np.testing.assert_array_equal(model.rate_limits, [4.0, math.inf, math.inf, 6.0])
    np.testing.assert_allclose(model.bandwidths, [50.0, 30.0, math.nan, 50.0])
    z = np.array([0.11, 0.12, 7.0, 0.14, 9.0])
    u = np.array([0.21, 0.22, 0.23, 0.24])
    np.testing.assert_array_equal(np.asarray(model.output(z, u)).ravel(), [0.11, 0.12, 0.23, 0.14])
    u_trim = np.array([0.05, -0.02, 0.01, 0.3])
    z0 = model.initial_state(u_trim)
    np.testing.assert_array_equal(z0, [0.05, -0.02, 0.0, 0.3, 0.0])
    np.testing.assert_array_equal(np.asarray(model.derivative(z0, u_trim)).ravel(), np.zeros(5))
    np.testing.assert_array_equal(np.asarray(model.output(z0, u_trim)).ravel(), u_trim)
    # symbolic: the output is an SX of 4 entries, the derivative of n_state
    zs, us = ca.SX.sym("z", 5), ca.SX.sym("u", 4)
    assert model.output(zs, us).shape == (4, 1) and model.derivative(zs, us).shape == (5, 1)


def test_ideal_model_is_the_identity():
    """Source: spec (ideal(): four ideal channels, no limits; no states; output u). Planted:
    is_ideal ignoring quantisation -> the quantised model counted as ideal, failed."""
    ideal = ActuatorModel.ideal()
    assert ideal.is_ideal and ideal.n_state == 0 and ideal.state_names == ()
    assert ideal.lower is None and ideal.upper is None
    u = ca.SX.sym("u", 4)
    assert ca.simplify(ideal.output(ca.SX(0, 1), u) - u).is_zero()
    assert ideal.derivative(np.zeros(0), [1, 2, 3, 4]).shape == (0, 1)
    np.testing.assert_array_equal(ideal.initial_state([1, 2, 3, 4]), np.zeros(0))
    assert not _model(lat={"quantization": 1e-3}).is_ideal
    assert ideal == ActuatorModel.ideal() and hash(ideal) == hash(ActuatorModel.ideal())


def test_library_arguments_are_checked():
    """Source: docs/architecture.md (a bad library argument is a ConfigError naming it); the
    same rules as the file. Planted: the rate-limit-without-dynamics check removed -> failed."""
    for kwargs, fragment in [
        ({"time_constant": -1.0}, "time_constant"),
        ({"time_constant": 0.1, "natural_frequency": 4.0, "damping": 0.5}, "not both"),
        ({"natural_frequency": 4.0}, "damping"),
        ({"damping": 0.5}, "damping"),
        ({"rate_limit": 2.0}, "rate state"),
        ({"quantization": math.nan}, "quantization"),
    ]:
        with pytest.raises(ConfigError, match=fragment):
            ServoChannel("lon", **kwargs)
    with pytest.raises(ConfigError, match="name"):
        ServoChannel("yaw")
    with pytest.raises(ConfigError, match="channels"):
        ActuatorModel((ServoChannel("lon"), ServoChannel("col"), ServoChannel("lat"), ServoChannel("ped")))
    with pytest.raises(ConfigError, match="both"):
        ActuatorModel(ActuatorModel.ideal().channels, lower=np.zeros(4))


# --------------------------------------------------------------------------- the airframe file


@pytest.fixture(scope="module")
def jiang_dict() -> dict:
    return yaml.safe_load(JIANG.read_text(encoding="utf-8"))


def _with(base: dict, actuators) -> dict:
    data = copy.deepcopy(base)
    data["actuators"] = actuators
    return data


@pytest.mark.parametrize("servo, key, fragments", [
    ({"time_constant": 0.03, "natural_frequency": 40.0, "damping": 0.7}, "actuators.lon.natural_frequency",
     ("not both", "time_constant = 0.03")),
    ({"natural_frequency": 40.0}, "actuators.lon.damping", ("damping ratio > 0", "found nothing")),
    ({"damping": 0.7}, "actuators.lon.damping", ("only with natural_frequency", "found damping = 0.7")),
    ({"rate_limit": 4.0}, "actuators.lon.rate_limit", ("rate state", "time_constant or natural_frequency")),
    ({"rate_limit": 4.0, "quantization": 1e-3}, "actuators.lon.rate_limit", ("rate state",)),
    ({"time_constant": 0.0}, "actuators.lon.time_constant", ("positive", "found 0.0")),
    ({"time_constant": 20.0}, "actuators.lon.time_constant", ("[0.0001, 10] s", "found 20.0")),
    ({"natural_frequency": 1e5, "damping": 0.7}, "actuators.lon.natural_frequency", ("rad/s", "found 100000.0")),
    ({"natural_frequency": 40.0, "damping": -0.7}, "actuators.lon.damping", ("positive", "found -0.7")),
    ({"time_constant": 0.03, "rate_limit": 1e9}, "actuators.lon.rate_limit", ("[0.001, 10000] rad/s",)),
    ({"quantization": 2.0}, "actuators.lon.quantization", ("[1e-09, 1] rad", "found 2.0")),
    ({"quantization": True}, "actuators.lon.quantization", ("finite real number", "bool")),
    ({"tau": 0.03}, "actuators.lon.tau", ("unknown key 'tau'", "time_constant")),
    (3.0, "actuators.lon", ("expected a mapping", "float 3.0")),
])
def test_schema_errors_name_the_file_and_the_key(tmp_path, jiang_dict, servo, key, fragments):
    """Source: spec (each rule of the ``actuators`` section; errors in the file's style: the
    file, the dotted key path, expected, found; one line). Planted: validate_default removed
    from ``damping`` -> natural_frequency without damping loaded ("DID NOT RAISE"), failed."""
    path = tmp_path / "servo.yaml"
    path.write_text(yaml.safe_dump(_with(jiang_dict, {"lon": servo})), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_airframe(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_unknown_command_and_empty_sections(jiang_dict):
    """Source: spec (commands col, lon, lat, ped; each optional; a missing one is ideal).
    Planted: Actuators without extra='forbid' (plain BaseModel) -> 'yaw' accepted, failed."""
    with pytest.raises(ConfigError, match=r"actuators\.yaw: unknown key 'yaw'"):
        airframe_from_dict(_with(jiang_dict, {"yaw": {"time_constant": 0.1}}))
    assert airframe_from_dict(_with(jiang_dict, {})).actuator_model() == ActuatorModel.ideal()
    assert airframe_from_dict(_with(jiang_dict, {"col": {}})).actuator_model().is_ideal
    assert load_airframe(JIANG).actuator_model() == ActuatorModel.ideal()


def test_actuator_model_of_the_file_and_content_hash(jiang_dict):
    """Source: spec (Airframe.actuator_model: the file's servos, ideal elsewhere, limits from
    actuator_limits; the content hash changes with ``actuators``). Planted (monkeypatched in a
    separate run): content_hash computed without the ``actuators`` key -> 1 distinct hash of
    5, failed."""
    servo = {"col": {"time_constant": 0.03, "rate_limit": 5.0, "quantization": 0.001},
             "lon": {"natural_frequency": 40.0, "damping": 0.7, "rate_limit": 4.0}}
    data = _with(jiang_dict, servo)
    data["actuator_limits"] = {"col": [-0.15, 0.3], "lon": [-0.3, 0.3], "lat": [-0.3, 0.3], "ped": [-0.5, 0.5]}
    af = airframe_from_dict(data)
    model = af.actuator_model()
    assert model.channels[0] == ServoChannel("col", rate_limit=5.0, time_constant=0.03, quantization=0.001)
    assert model.channels[1] == ServoChannel("lon", rate_limit=4.0, natural_frequency=40.0, damping=0.7)
    assert model.channels[2] == ServoChannel("lat") and model.channels[3] == ServoChannel("ped")
    np.testing.assert_array_equal(model.lower, af.actuator_lower)
    np.testing.assert_array_equal(model.upper, af.actuator_upper)
    assert airframe_from_dict(af.to_dict()) == af
    hashes = {af.content_hash()}
    for changed in ({**servo, "lon": {**servo["lon"], "damping": 0.71}},
                    {**servo, "ped": {"quantization": 1e-3}}, {"col": servo["col"]}):
        other = _with(data, changed)
        hashes.add(airframe_from_dict(other).content_hash())
    without = copy.deepcopy(data)
    del without["actuators"]
    hashes.add(airframe_from_dict(without).content_hash())
    assert len(hashes) == 5


def test_servos_file_is_table1_plus_actuators():
    """Source: Table 1 (models/jiang2019.yaml, unchanged) and spec (models/jiang2019_servos.yaml:
    the same airframe plus actuator_limits and actuators of the digital-servo class; every
    number with its source). Planted: Z_col changed in the servos file -> failed."""
    base, servos = load_airframe(JIANG).to_dict(), load_airframe(SERVOS).to_dict()
    for d in (base, servos):
        d.pop("name"), d.pop("description")
    extra = {k: servos.pop(k) for k in ("actuator_limits", "actuators")}
    assert servos == base
    model = load_airframe(SERVOS).actuator_model()
    assert model.n_state == 6 and all(c.order for c in model.channels)
    assert np.all((0.02 <= 1 / model.bandwidths) & (1 / model.bandwidths <= 0.04))   # 20-40 ms
    assert np.all((1.0 <= model.rate_limits) & (model.rate_limits <= 10.0))           # a few rad/s
    travel = model.upper - model.lower
    steps = np.array([c.quantization for c in model.channels])
    np.testing.assert_allclose(steps, travel / 4096, rtol=0.01)                       # 12 bits
    assert set(extra["actuators"]) == set(sig.COMMAND.names)
    text = SERVOS.read_text(encoding="utf-8")
    for line in text.split("actuator_limits:", 1)[1].splitlines():
        if line.strip() and not line.lstrip().startswith("#") and ":" in line and line.rstrip()[-1] != ":":
            assert "#" in line and ("assumption" in line or "Table" in line), line


def test_servos_file_hover_trim_is_inside_the_limits():
    """Source: Eqs. (35)-(36) at hover (FeedbackLinearization.hover_trim, with and without the
    flapping of Eq. 38) and the file's actuator_limits: the trim is well inside (margin >= 0.1
    rad on every command; measured: the trim is [0, 0, 0, 0], margins 0.15, 0.3, 0.3, 0.5 rad).
    Planted: col limits [0.05, 0.3] in the file -> margin -0.05 rad, failed."""
    af = load_airframe(SERVOS)
    for flapping in (True, False):
        trim = FeedbackLinearization(HeliModel(af, flapping=flapping)).hover_trim()
        assert trim.residual < 1e-9
        margin = np.minimum(trim.commands - af.actuator_lower, af.actuator_upper - trim.commands)
        assert np.all(margin >= 0.1), margin
        z0 = af.actuator_model().initial_state(trim.commands)
        np.testing.assert_array_equal(np.asarray(af.actuator_model().derivative(z0, trim.commands)).ravel(), 0.0)
