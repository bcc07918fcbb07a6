"""Bad input everywhere is one line and exit 2, and touches nothing (the robustness issue).

Sources: the rules of docs/design.md#errors (one line naming the file and the key) and
docs/files.md (the bounds of every key); the unflyable-reference numbers are checked
against an independent numpy computation of ``m ||g e3 - P_d''||`` from Eq. (39) with the
order-9 blend written out from its polynomial; memory estimates against hand arithmetic.
"""

from __future__ import annotations

import math
import os
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.polynomial import Polynomial

from workbench.cli import main
from workbench.config import MAX_FILE_BYTES, MAX_SEED
from workbench.design.controller import minimum_thrust
from workbench.errors import ConfigError, SimulationError
from workbench.model.airframe import load_airframe
from workbench.simulation import references as R
from workbench.simulation.disturbances import WindModel
from workbench.simulation.reference_checks import TILT_LIMIT, check_samples, flight_demand
from workbench.simulation.scenario import SAMPLE_FLOATS, Scenario
from workbench.study import load_study

ROOT = Path(__file__).resolve().parents[1]
AIRFRAME = ROOT / "models" / "jiang2019.yaml"
DESIGNS = ROOT / "designs" / "jiang2019"


def study_file(tmp_path: Path, scenario: dict | None = None, name: str = "study.yaml", **top) -> Path:
    """A one-design study (pp.yaml) of 1 s at 1 ms, with ``scenario`` keys replaced."""
    data = {
        "name": "t",
        "airframe": str(AIRFRAME),
        "designs": [str(DESIGNS / "pp.yaml")],
        "scenario": {"duration": 1.0, "sample_time": 0.001} | (scenario or {}),
    } | top
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def rejected(path: Path) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_study(path)
    assert info.value.file == str(path)
    return info.value


def one_line_exit_2(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
    return err


# ----------------------------------------------------------------------------- non-regular files
class TestNonRegularFiles:
    @pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
    def test_dev_zero_is_refused_without_reading(self, capsys):
        err = one_line_exit_2(capsys, ["inspect", "/dev/zero"])
        assert "a character device" in err and "regular file" in err

    def test_fifo_is_refused_without_blocking(self, tmp_path, capsys):
        fifo = tmp_path / "airframe.yaml"
        os.mkfifo(fifo)
        outcome = {}
        worker = threading.Thread(target=lambda: outcome.update(rc=main(["inspect", str(fifo)])), daemon=True)
        worker.start()
        worker.join(10)
        if worker.is_alive():  # unblock the reader so that the test process ends
            fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
            os.close(fd)
            worker.join(10)
            pytest.fail("reading a FIFO blocked")
        assert outcome["rc"] == 2
        err = capsys.readouterr().err
        assert "named pipe (FIFO)" in err and err.count("\n") == 1

    def test_oversized_file_is_refused_with_its_size(self, tmp_path, capsys):
        big = tmp_path / "big.yaml"
        with open(big, "wb") as fh:  # sparse: no 4 MiB written
            fh.truncate(MAX_FILE_BYTES + 1)
        err = one_line_exit_2(capsys, ["inspect", str(big)])
        assert f"at most {MAX_FILE_BYTES} bytes, found {MAX_FILE_BYTES + 1} bytes" in err

    def test_a_study_naming_a_device_as_its_airframe(self, tmp_path):
        if not os.path.exists("/dev/zero"):
            pytest.skip("needs /dev/zero")
        err = rejected(study_file(tmp_path, airframe="/dev/zero"))
        assert err.key == "airframe" and "character device" in str(err)


# ----------------------------------------------------------------------------- numbers at the edges
class TestEdgeNumbers:
    @pytest.mark.parametrize("key", ["wind", "disturbances"])
    def test_seed_of_2_to_64_is_one_line(self, tmp_path, key):
        err = rejected(study_file(tmp_path, {key: {"seed": 2**64}}))
        assert err.key == f"scenario.{key}.seed" and "< 2**63" in str(err) and "18446744073709551616" in str(err)

    def test_largest_seed_is_accepted(self, tmp_path):
        study = load_study(study_file(tmp_path, {"wind": {"seed": MAX_SEED}}))
        assert study.scenario.seed == 2**63 - 1

    def test_library_seeds_are_bounded(self):
        with pytest.raises(ConfigError, match=r"^seed: expected an integer <= 9223372036854775807"):
            Scenario(seed=2**64)
        with pytest.raises(ConfigError, match=r"^uncertainty_seed: expected an integer <= "):
            Scenario(uncertainty_seed=2**63)
        with pytest.raises(ConfigError, match=r"^seed: expected an integer <= "):
            WindModel().samples(3, 0.001, 2**64)

    def test_mass_1e308_is_one_line_naming_the_range(self, tmp_path, capsys):
        text = AIRFRAME.read_text()
        assert "\nmass: 8.2 " in text
        p = tmp_path / "heavy.yaml"
        p.write_text(text.replace("\nmass: 8.2 ", "\nmass: 1.0e+308 "))
        err = one_line_exit_2(capsys, ["inspect", str(p)])
        assert f"{p}: mass: expected a number in [0.001, 100000] kg" in err and "found 1e+308" in err

    def test_tiny_tau_f_and_huge_control_matrix_are_refused(self, tmp_path):
        text = AIRFRAME.read_text()
        for old, new, key in [("tau_f: 0.1 ", "tau_f: 1.0e-300 ", "flapping.tau_f"),
                              ("[0.0, 894.5, 0.0, 0.0]", "[0.0, 1.0e+300, 0.0, 0.0]", "rotor.control_matrix[1][1]")]:
            assert old in text
            p = tmp_path / "af.yaml"
            p.write_text(text.replace(old, new))
            with pytest.raises(ConfigError) as info:
                load_airframe(p)
            assert info.value.key == key

    def test_memory_estimate_is_samples_times_states_times_8(self):
        sc = Scenario(duration=30.0)
        # 30 001 samples of 160 floats, plus 1.5 kB of the one unrolled substep
        assert SAMPLE_FLOATS == 160
        assert sc.memory_estimate(0.001) == pytest.approx(30001 * 160 * 8 + 1500, rel=1e-12)
        assert sc.n_steps(0.001) == 30000

    def test_duration_1e9_is_refused_before_allocating(self, tmp_path):
        err = rejected(study_file(tmp_path, {"duration": 1.0e9}))
        assert err.key == "scenario.duration"
        assert "1.28e+06 GB" in str(err) and "memory limit of 4 GB" in str(err) and "scenario.memory_limit" in str(err)

    def test_the_limit_is_explicit_in_library_and_file(self, tmp_path):
        small = Scenario(duration=30.0, memory_limit=0.01)  # 38 MB needed
        with pytest.raises(SimulationError, match=r"needs about 0.0384 GB .* above the memory limit of 0.01 GB"):
            small.n_steps(0.001)
        assert Scenario(duration=30.0, memory_limit=None).n_steps(0.001) == 30000
        err = rejected(study_file(tmp_path, {"memory_limit": 0.001}))
        assert err.key == "scenario.duration" and "above the memory limit of 0.001 GB" in str(err)
        assert load_study(study_file(tmp_path, {"memory_limit": None}, name="s2.yaml")).scenario.memory_limit is None

    def test_substeps_1e6_is_refused(self, tmp_path):
        err = rejected(study_file(tmp_path, {"substeps": 10**6}))
        assert err.key == "scenario.substeps"
        with pytest.raises(ConfigError, match=r"^substeps: expected an integer <= 1000"):
            Scenario(substeps=10**6)


# ----------------------------------------------------------------------------- expressions
class TestOverflowingExpressions:
    @pytest.mark.parametrize(("x", "entry", "value", "time"), [
        ("t**1e6", "ref_ddx", f"{1e6 * (1e6 - 1):.6g}", "t = 1 s"),  # x'' = 1e6 (1e6 - 1) t**(1e6 - 2)
        ("exp(1000*t)", "ref_d3x", "1e+09", "t = 0 s"),   # 1000**3 at t = 0
        ("log(t)", "ref_x", "-inf", "t = 0 s"),
        # 1/(t - 0.5): x_d'''' = 24 / (t - 0.5)**5 passes 1e6 before the pole, first at t = 0.381 s
        ("1/(t - 0.5)", "ref_d4x", f"{24 / (0.381 - 0.5)**5:.6g}", "t = 0.381 s"),
    ])
    def test_named_with_the_expression_and_the_time(self, tmp_path, x, entry, value, time):
        err = rejected(study_file(tmp_path, {"reference": {"type": "expressions", "x": x, "y": 0, "z": 0}}))
        assert err.key == "scenario.reference"
        msg = str(err)
        assert f"entry {entry} (x = {x!r})" in msg and f"is {value} at {time}" in msg

    def test_a_derivative_that_blows_up_is_refused_not_hung(self, tmp_path):
        """A product of 35 sines: by the product rule its k-th derivative has about 35**k
        terms of 35 factors (9e4 sympy nodes at order 2, 1e8 at order 4), which hung sympy for
        minutes; the bound on the size of each derivative refuses it at order 2."""
        x = "*".join(f"sin({k}*t)" for k in range(1, 36))
        err = rejected(study_file(tmp_path, {"reference": {"type": "expressions", "x": x, "y": 0, "z": 0}}))
        assert err.key == "scenario.reference"
        assert f"derivative of order 2 of x has more than {R.MAX_DERIVATIVE_NODES} operations" in str(err)

    def test_the_derivative_bound_leaves_the_built_in_references_alone(self):
        """The smoothed figure-8 (the largest built-in reference) is far inside the bound."""
        import sympy as sp

        pos, _ = R.figure_eight(smooth=3.0).derivatives
        largest = max(sum(1 for _ in sp.preorder_traversal(c)) for triple in pos for c in triple)
        assert largest < R.MAX_DERIVATIVE_NODES / 20  # measured: 740 nodes, the 4th derivative of x_d

    def test_library_function_returns_the_samples(self):
        t = np.arange(11) * 0.1
        refs = check_samples(R.from_expressions("3*sin(t)", "0", "0"), t)
        assert refs.shape == (11, 18)
        np.testing.assert_allclose(refs[:, 0], 3 * np.sin(t), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(refs[:, 12], 3 * np.sin(t), rtol=1e-14, atol=1e-15)  # x'''' = x


# ----------------------------------------------------------------------------- unflyable references
def _eq39_smooth_demand(t, tau, m=8.2, g=9.8):
    """m ||g e3 - P_d''|| and its tilt (deg) from Eq. (39) blended by sigma((t - 7)/tau), in numpy."""
    sigma = Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
    s = (t - 7.0) / tau
    inside = (s > 0) & (s < 1)
    sc = np.clip(s, 0.0, 1.0)
    sg, d1, d2 = sigma(sc), np.where(inside, sigma.deriv(1)(sc) / tau, 0.0), np.where(inside, sigma.deriv(2)(sc) / tau**2, 0.0)
    w1, w2, u = 2 * np.pi / 23, 4 * np.pi / 23, t - 7.0
    x8, dx8, ddx8 = 20 * (1 - np.cos(w1 * u)), 20 * w1 * np.sin(w1 * u), 20 * w1**2 * np.cos(w1 * u)
    y8, dy8, ddy8 = 10 * np.sin(w2 * u), 10 * w2 * np.cos(w2 * u), -10 * w2**2 * np.sin(w2 * u)
    ddx = d2 * x8 + 2 * d1 * dx8 + sg * ddx8
    ddy = d2 * y8 + 2 * d1 * dy8 + sg * ddy8
    ddz = -(-7.0) * 0.3**2 * np.exp(-0.3 * t)
    f = np.stack([-ddx, -ddy, g - ddz], axis=1)
    norm = np.linalg.norm(f, axis=1)
    return m * norm, np.degrees(np.arccos(f[:, 2] / norm))


class TestUnflyableReferences:
    def test_smooth_1_numbers_against_numpy(self, tmp_path):
        t = np.arange(30001) * 0.001
        thrust, tilt = _eq39_smooth_demand(t, 1.0)
        lib = flight_demand(R.figure_eight(smooth=1.0), t, 9.8)
        np.testing.assert_allclose(8.2 * lib.specific_force, thrust, rtol=1e-10)
        np.testing.assert_allclose(lib.tilt, tilt, rtol=0, atol=1e-8)
        k = int(np.argmax(tilt))
        assert 7.39 < t[k] < 7.41 and 75.3 < tilt[k] < 75.5 and 3.9 < thrust[k] / (8.2 * 9.8) < 4.0
        err = rejected(study_file(tmp_path, {"duration": 30.0, "reference": {"type": "figure_eight", "smooth": 1.0}}))
        assert err.key == "scenario.reference"
        assert (f"at t = {t[k]:.4g} s it demands the thrust m ||g e3 - P_d''|| = {thrust[k]:.4g} N "
                f"({thrust[k] / (8.2 * 9.8):.3g} g) tilted {tilt[k]:.3g} deg") in str(err)
        assert f"above the tilt limit of {TILT_LIMIT:g} deg" in str(err) and "scenario.allow_unflyable" in str(err)

    def test_the_suggested_smoothing_and_the_paper_pass(self, tmp_path):
        t = np.arange(30001) * 0.001
        thrust, tilt = _eq39_smooth_demand(t, 3.0)
        assert tilt.max() < TILT_LIMIT and thrust.min() > minimum_thrust(load_airframe(AIRFRAME))
        load_study(study_file(tmp_path, {"duration": 30.0, "reference": {"type": "figure_eight", "smooth": 3.0}}))
        paper = load_study(DESIGNS / "study.yaml")
        assert paper.scenario.reference.name == "figure_eight"
        assert "smooth: null          # e.g. 3.0" in (DESIGNS / "study.yaml").read_text()

    def test_allow_unflyable_runs_it_anyway(self, tmp_path):
        study = load_study(study_file(tmp_path, {"duration": 30.0, "allow_unflyable": True,
                                                 "reference": {"type": "figure_eight", "smooth": 1.0}}))
        assert study.scenario.reference.name == "figure_eight_smooth"

    def test_a_dive_faster_than_g_trips_the_thrust_guard(self, tmp_path):
        # z'' = 12 m/s^2 down (NED): g e3 - P'' = -2.2 e3, a thrust of m 2.2 = 18.04 N pointing down,
        # above the guard 0.05 m g = 4.018 N but tilted 180 deg (inverted) -> the tilt limit
        err = rejected(study_file(tmp_path, {"reference": {"type": "expressions", "x": 0, "y": 0, "z": "6*t**2"}}))
        assert "= 18.04 N" in str(err) and "tilted 180 deg" in str(err)
        # z'' = g exactly: free fall, no thrust at all -> the thrust guard
        err = rejected(study_file(tmp_path, {"reference": {"type": "expressions", "x": 0, "y": 0, "z": "4.9*t**2"}}))
        assert "= 0 N" in str(err) and "at or below the controller's thrust guard of 4.018 N" in str(err)


# ----------------------------------------------------------------------------- inconsistent settings
class TestInconsistentSettings:
    def test_window_start_after_the_end(self, tmp_path):
        err = rejected(study_file(tmp_path, metrics={"window_start": 40.0}))
        assert err.key == "metrics.window_start" and "before the end of the run (duration 1 s), found 40 s" in str(err)
        load_study(study_file(tmp_path, metrics={"window_start": 0.5}, name="ok.yaml"))


# ----------------------------------------------------------------------------- output directories
def _snapshot(directory: Path) -> dict:
    return {p.relative_to(directory): (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(directory.rglob("*"))
            if p.is_file()}


class TestOutputDirectorySafety:
    @pytest.fixture
    def report_dir(self, tmp_path):
        out = tmp_path / "report"
        (out / "series").mkdir(parents=True)
        for name, text in [("index.html", "<html>old</html>"), ("metrics.csv", "design,rms\n"),
                           ("series/pp.csv", "t\n0\n")]:
            (out / name).write_text(text)
            os.utime(out / name, ns=(10**18, 10**18))
        return out

    @pytest.mark.parametrize(("scenario", "top"), [
        ({"reference": {"type": "figure_eight", "smooth": 1.0}, "duration": 30.0}, {}),
        ({"duration": 1.0e9}, {}),
        ({}, {"metrics": {"window_start": 5.0}}),
        ({"wind": {"seed": 2**64}}, {}),
    ])
    def test_a_rejected_study_leaves_the_report_directory_as_it_was(self, tmp_path, capsys, report_dir, scenario,
                                                                    top):
        before = _snapshot(report_dir)
        one_line_exit_2(capsys, ["compare", str(study_file(tmp_path, scenario, **top)), "-o", str(report_dir),
                                 "--quiet"])
        assert _snapshot(report_dir) == before

    def test_compare_into_a_campaign_directory_is_refused(self, tmp_path, capsys, report_dir):
        (report_dir / "campaign.json").write_text("{}")
        before = _snapshot(report_dir)
        err = one_line_exit_2(capsys, ["compare", str(study_file(tmp_path)), "-o", str(report_dir), "--quiet"])
        assert "campaign" in err and "campaign.json" in err
        assert _snapshot(report_dir) == before


# ----------------------------------------------------------------------------- compare's exit 1
class TestCompareExit:
    def test_a_design_that_fails_to_synthesise_exits_1_with_one_line(self, tmp_path, capsys):
        text = (DESIGNS / "pp_ism.yaml").read_text().replace("name: pp_ism\n", "name: pp_ism_singular\n")
        old = "  ism:\n    manifold: projection\n"
        assert old in text
        zeros = "[" + ", ".join(["[" + ", ".join(["0"] * 12) + "]"] * 3) + "]"
        broken = tmp_path / "broken.yaml"
        broken.write_text(text.replace(old, "  ism:\n    manifold: {matrix: " + zeros + "}\n"))
        study = study_file(tmp_path, {"duration": 0.01}, designs=[str(broken)])
        out = tmp_path / "report"
        assert main(["compare", str(study), "-o", str(out), "--quiet"]) == 1
        captured = capsys.readouterr()
        assert captured.err.count("\n") == 1 and "Traceback" not in captured.err
        assert captured.err.startswith("error: 1 of 1 designs failed: pp_ism_singular (design): ")
        assert "singular" in captured.err
        html = (out / "index.html").read_text()
        assert "pp_ism_singular" in html and "failed: " in html and "singular" in html

    def test_a_study_that_runs_exits_0(self, tmp_path, capsys):
        study = study_file(tmp_path, {"duration": 0.01}, simulation={"backend": "python"})
        assert main(["compare", str(study), "-o", str(tmp_path / "r"), "--quiet"]) == 0
        assert capsys.readouterr().err == ""
        assert math.isfinite(float((tmp_path / "r" / "metrics.csv").read_text().splitlines()[1].split(",")[1]))


def test_atomic_text_write_replaces_whole_files_or_nothing(tmp_path):
    """config.write_text_atomic (the identify, tune and report outputs): a new file appears
    whole; a write that cannot happen (a directory in the way) is one ConfigError naming the
    path, leaves what was there, and leaves no temporary file behind."""
    from workbench.config import write_text_atomic

    target = write_text_atomic(tmp_path / "sub" / "a.txt", "one\ntwo\n")
    assert target.read_bytes() == b"one\ntwo\n"
    (tmp_path / "sub" / "b.txt").mkdir()
    (tmp_path / "sub" / "b.txt" / "keep").write_text("kept")
    with pytest.raises(ConfigError) as err:
        write_text_atomic(tmp_path / "sub" / "b.txt", "new")
    assert str(err.value).startswith(f"{tmp_path / 'sub' / 'b.txt'}: cannot write")
    assert (tmp_path / "sub" / "b.txt" / "keep").read_text() == "kept"
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["a.txt", "b.txt"]
