"""The CSV and MAT exports of a SimResult, read back by the tools other people use.

Source: the robustness issue (exports that other tools read without surprise), after a review
of the files in MATLAB/Octave and pandas: ``.mat`` series of one length
(``[t u]`` and ``plot(t, u)`` must work), units and descriptions in the files (from
:mod:`workbench.signals`), a CSV whose first line is its header (``pandas.read_csv`` and the
``csv`` module with no options) with the metadata and units in a sidecar ``<name>.json``,
and no absolute path of the machine in any of them.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pandas as pd
import pytest
import scipy.io

from workbench import signals as sig
from workbench.errors import ConfigError
from workbench.simulation.result import REF_NAMES, SimResult

N = 6
TS = 0.25


def _result(diverged: bool = False) -> SimResult:
    """A result with every entry distinct (row k, column j -> a number of its own), so a
    shifted or swapped column shows; 12 rigid states, two sliding variables each."""
    aux_names = sig.aux_names(3, 1)
    cs_names = sig.controller_state_names(("z_P[0]",), ("z_psi[0]",))
    grid = lambda rows, cols, base: base + 100.0 * np.arange(rows)[:, None] + np.arange(cols)[None, :]
    return SimResult(
        design="synthetic", t=np.arange(N + 1) * TS, x=grid(N + 1, 12, 0.1), u=grid(N, 4, 0.2),
        ref=grid(N + 1, 18, 0.3), aux=grid(N, len(aux_names), 0.4), aux_names=aux_names,
        wind=grid(N, 2, 0.5), status=np.arange(N) % 2, health=np.arange(N) % 3,
        diverged=diverged, divergence_time=(3 * TS if diverged else None), divergence_index=(3 if diverged else None),
        divergence_reason=("t = 0.75 s: test" if diverged else None),
        settings={"sample_time": TS, "n_steps": N, "wind": {"mean": [5.0, 5.0]}, "smooth": None,
                  "bound": math.inf},
        state_names=sig.STATE.names[:12], controller_state=grid(N + 1, len(cs_names), 0.6),
        controller_state_names=cs_names, timing={"run": 0.01},
    )


# ----------------------------------------------------------------------------- MAT
def test_mat_series_have_one_row_per_sample_time(tmp_path):
    """Every series has the rows of t (N+1): per-step arrays hold step k in row k and NaN in
    the last row; [t u] works (the Octave failure of the review: 3001x1 against 3000x4)."""
    r = _result()
    r.to_mat(tmp_path / "r.mat")
    m = scipy.io.loadmat(tmp_path / "r.mat")
    assert m["t"].shape == (N + 1, 1)
    for name, per_step in (("x", None), ("ref", None), ("controller_state", None), ("u", r.u), ("aux", r.aux),
                           ("wind", r.wind), ("status", r.status), ("health", r.health)):
        assert m[name].shape[0] == N + 1, name
        if per_step is not None:
            np.testing.assert_array_equal(m[name][:-1], np.asarray(per_step, float).reshape(N, -1), err_msg=name)
            assert np.all(np.isnan(m[name][-1])), name
    np.testing.assert_array_equal(m["x"], r.x)
    np.testing.assert_array_equal(np.hstack([m["t"], m["u"]])[:-1, 1:], r.u)


def test_mat_every_keeps_rows_aligned(tmp_path):
    """every=2: row i of every series is sample 2 i (the command applied from that time)."""
    r = _result()
    r.to_mat(tmp_path / "r.mat", every=2)
    m = scipy.io.loadmat(tmp_path / "r.mat")
    np.testing.assert_array_equal(m["t"][:, 0], r.t[::2])
    np.testing.assert_array_equal(m["u"][:3], r.u[::2])  # samples 0, 2, 4
    assert np.all(np.isnan(m["u"][3]))  # sample 6 = N: no step after it
    assert all(m[k].shape[0] == 4 for k in ("x", "u", "aux", "wind", "status", "health", "ref"))


def _cells(a) -> list[str]:
    return [str(np.asarray(v).reshape(-1)[0]) for v in np.asarray(a).reshape(-1)]


def test_mat_carries_units_and_descriptions(tmp_path):
    """units.<series> is a cell array with one unit per column (from workbench.signals);
    descriptions.<variable> says which sample each row is."""
    r = _result()
    r.to_mat(tmp_path / "r.mat")
    m = scipy.io.loadmat(tmp_path / "r.mat", squeeze_me=False)
    units = m["units"][0, 0]
    assert str(units["t"][0]) == "s"
    assert _cells(units["x"]) == list(sig.STATE.units[:12])
    assert _cells(units["ref"]) == list(sig.REFERENCE.units)
    assert _cells(units["u"]) == list(sig.COMMAND.units) == ["rad"] * 4
    assert _cells(units["wind"]) == ["m/s", "m/s"]
    aux_units = dict(zip(r.aux_names, _cells(units["aux"])))
    assert aux_units["e_P1x"] == "m" and aux_units["e_P2y"] == "m/s" and aux_units["e_P4z"] == "m/s^3"
    assert aux_units["e_psi2"] == "rad/s" and aux_units["u_P[x]"] == "m/s^4" and aux_units["u_psi"] == "rad/s^2"
    assert aux_units["s_P[0]"] == "-"
    assert _cells(units["controller_state"])[:2] == ["N", "N/s"]
    assert _cells(m["wind_names"]) == list(sig.WIND.names)
    desc = m["descriptions"][0, 0]
    assert "[t_k, t_k+1)" in str(desc["u"][0]) and "NaN in the last row" in str(desc["u"][0])
    assert "at t_k" in str(desc["x"][0])
    assert set(desc.dtype.names) >= {"t", "x", "u", "ref", "aux", "wind", "status", "health", "controller_state"}


# ----------------------------------------------------------------------------- CSV
def test_csv_header_is_the_first_line(tmp_path):
    """pandas.read_csv and csv.reader with no options: the first line names the columns,
    every other line is one sample time; the per-step columns are empty in the last row."""
    r = _result()
    r.to_csv(tmp_path / "r.csv")
    names, data = r._columns()
    with (tmp_path / "r.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == names and len(rows) == N + 2
    assert all(len(row) == len(names) for row in rows)
    df = pd.read_csv(tmp_path / "r.csv")
    assert list(df.columns) == names and len(df) == N + 1
    np.testing.assert_array_equal(df["t"].to_numpy(), r.t)
    np.testing.assert_array_equal(df[list(sig.STATE.names[:12])].to_numpy(), r.x)
    np.testing.assert_array_equal(df[[f"u_{c}" for c in sig.COMMAND.names]].to_numpy()[:-1], r.u)
    assert df[["u_col", "wind_x", "status"]].iloc[-1].isna().all()
    np.testing.assert_array_equal(df[list(REF_NAMES)].to_numpy(), r.ref)


def test_csv_sidecar_holds_metadata_and_units(tmp_path):
    """<name>.json beside the CSV: metadata (design, divergence, settings), one entry per
    column with its unit (and, for the layouts, its meaning), strict JSON (no NaN/Infinity)."""
    r = _result(diverged=True)
    sidecar = r.to_csv(tmp_path / "r.csv", every=2)
    assert sidecar == tmp_path / "r.json"
    text = sidecar.read_text()
    meta = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert meta["csv"] == "r.csv" and meta["every"] == 2 and meta["rows"] == 4
    assert meta["design"] == "synthetic" and meta["diverged"] is True and meta["divergence_time"] == 0.75
    assert meta["settings"]["smooth"] is None and meta["settings"]["bound"] is None  # inf: not JSON
    assert meta["settings"]["wind"]["mean"] == [5.0, 5.0]
    columns = meta["columns"]
    assert [c["name"] for c in columns] == list(pd.read_csv(tmp_path / "r.csv").columns)
    unit = {c["name"]: c["unit"] for c in columns}
    assert unit["t"] == "s" and unit["x"] == "m" and unit["w"] == "m/s" and unit["psi"] == "rad"
    assert unit["ref_ddz"] == "m/s^2" and unit["u_ped"] == "rad" and unit["wind_y"] == "m/s"
    assert unit["e_P3x"] == "m/s^2" and unit["ctrl_T_m"] == "N" and unit["status"] == "-"
    # the units are those of the notebook's DataFrame (one rule, column_unit)
    assert [f"{c['name']} [{c['unit']}]" for c in columns[1:]] == list(r.to_dataframe().columns)
    described = {c["name"]: c.get("description") for c in columns}
    assert described["z"] == "down position" and "held over" in described["u_col"]


def test_csv_path_must_not_be_its_own_sidecar(tmp_path):
    with pytest.raises(ConfigError, match="must not end in .json"):
        _result().to_csv(tmp_path / "r.json")


# ----------------------------------------------------------------------------- no machine path
def test_compiled_run_settings_name_no_absolute_path(tmp_path):
    """A compiled run's settings (in the .mat and the sidecar) name the build cache's
    library by its file name only: no absolute path of the machine in the exports."""
    import workbench as wb

    cache = tmp_path / "cache"
    d = wb.load_design("designs/jiang2019/pp.yaml")
    r = wb.simulate(d, wb.Scenario(duration=0.02), backend="compiled", cache_dir=cache)
    lib = r.settings["build"]["library"]
    assert (cache / lib).is_file() and "/" not in lib
    r.to_csv(tmp_path / "r.csv")
    r.to_mat(tmp_path / "r.mat")
    assert str(tmp_path) not in (tmp_path / "r.json").read_text()
    raw = scipy.io.loadmat(tmp_path / "r.mat")
    assert str(raw["settings"][0, 0]["build"][0, 0]["library"][0]) == lib


def test_generated_c_names_no_absolute_path(tmp_path):
    """The generated C package (README, header comment, manifest) names the design and
    airframe files by file name and sha256: neither the checkout's nor the output's
    directory appears in any file."""
    import hashlib

    import workbench as wb
    from tests.conftest import ROOT

    design_file = ROOT / "designs" / "jiang2019" / "pp.yaml"
    res = wb.generate_c(wb.load_design(design_file), tmp_path / "c")
    for p in res.paths:
        text = p.read_text()
        assert str(ROOT) not in text and str(tmp_path) not in text, p.name
    desc = json.loads(res.files["manifest"].read_text())
    assert desc["design_source"] == "pp.yaml"
    assert desc["design_sha256"] == hashlib.sha256(design_file.read_bytes()).hexdigest()
    assert desc["airframe"]["source"] == "jiang2019.yaml"
    assert desc["airframe"]["sha256"] == hashlib.sha256((ROOT / "models" / "jiang2019.yaml").read_bytes()).hexdigest()
    assert f"`pp.yaml` (sha256 `{desc['design_sha256'][:16]}" in res.files["readme"].read_text()


@pytest.mark.slow  # a whole `compare` (synthesis, verification, figures): about 4 s warm
def test_report_files_name_no_absolute_path(tmp_path, monkeypatch):
    """`workbench compare` run from outside the checkout: index.html, metrics.csv, the
    sidecars and the .mat settings name no directory of the machine (the study, airframe and
    design files by file name and sha256, the build library by file name)."""
    import yaml

    from tests.conftest import ROOT
    from workbench.cli import main

    study = {"name": "paths", "airframe": str(ROOT / "models" / "jiang2019.yaml"),
             "designs": [str(ROOT / "designs" / "jiang2019" / "pp.yaml")],
             "scenario": {"duration": 0.05, "sample_time": 0.001}}
    (tmp_path / "study.yaml").write_text(yaml.safe_dump(study))
    monkeypatch.chdir(tmp_path)  # nothing of the checkout is under the working directory
    # the build cache the other tests use from the checkout (compiled once, shared)
    monkeypatch.setenv("WORKBENCH_CACHE", str(ROOT / ".workbench_cache"))
    assert main(["compare", str(tmp_path / "study.yaml"), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    out = tmp_path / "out"
    files = [out / "index.html", out / "metrics.csv", *sorted((out / "series").glob("*.json"))]
    assert len(files) == 3
    for p in files:
        text = p.read_text()
        assert str(ROOT) not in text and str(tmp_path) not in text, p.name
    html = (out / "index.html").read_text()
    assert "study.yaml (sha256 " in html and "jiang2019.yaml (sha256 " in html
    m = scipy.io.loadmat(out / "series" / "pp.mat")
    assert "/" not in str(m["settings"][0, 0]["build"][0, 0]["library"][0])
