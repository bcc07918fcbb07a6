"""Monte Carlo campaigns (issue: robustness campaigns on local cores or a Dask cluster).

Sources: the issue's requirements (same seed same table whatever the workers or the
scheduler; a killed and restarted campaign ends with the rows of an uninterrupted one;
a Dask LocalCluster on loopback gives the local rows; divergences are failures with their
sample ids); the paper's description of Delta (uniform on (-0.5, 0.5), Sec. 4).
"""

from __future__ import annotations

import csv
import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.test_study import DESIGNS, ROOT, design_variant
from workbench.model import load_airframe
from workbench.design import load_design
from workbench.errors import ConfigError
from workbench.campaign import ROW_FIELDS, draw_sample, load_campaign, rerun_sample, run_campaign
from workbench.simulation import ClosedLoop
from workbench.study import load_study

N = 4


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    """Two paper designs and an unstable one, 2 s, perturbed plant (10 % on everything)."""
    tmp = tmp_path_factory.mktemp("mc_study")
    unstable = design_variant(tmp, "pp", "pp_unstable", ("poles: [-1, -4, -15, -30]", "poles: [10, -4, -15, -30]"))
    study = {
        "name": "mc_test",
        "airframe": str(ROOT / "models" / "jiang2019.yaml"),
        "designs": [str(DESIGNS / "pp.yaml"), str(DESIGNS / "pp_output_ism.yaml"), str(unstable)],
        "scenario": {"duration": 2.0, "sample_time": 0.001, "reference": {"type": "hover"}},
        "montecarlo": {"uncertainty": "random", "perturbations": {"mass": 0.1, "inertia": 0.1, "control_matrix": 0.1}},
    }
    path = tmp / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("mc_cache")


@pytest.fixture(scope="module")
def reference_run(small_study, cache, tmp_path_factory):
    out = tmp_path_factory.mktemp("mc_ref")
    return run_campaign(small_study, N, out, seed=7, workers=1, cache_dir=cache)


def _table(path: Path) -> str:
    return (Path(path) / "samples.csv").read_text()


def test_draws_follow_the_paper_and_the_seed(small_study):
    """Delta uniform on (-0.5, 0.5) (Sec. 4); sample i depends only on (seed, i)."""
    study = load_study(small_study)
    a, b = draw_sample(study, 7, 3), draw_sample(study, 7, 3)
    assert np.array_equal(a.delta, b.delta) and a.wind_seed == b.wind_seed and a.airframe == b.airframe
    assert np.all(np.abs(a.delta) < 0.5)
    c = draw_sample(study, 8, 3)
    assert not np.array_equal(a.delta, c.delta)
    assert 0.9 <= a.factors["mass"] <= 1.1 and a.airframe.mass == pytest.approx(8.2 * a.factors["mass"])
    assert a.factors["Z_w"] == 1.0  # not perturbed in this study


def test_rows_and_failures(reference_run):
    """One row per (sample, design); the unstable design fails on every sample, with its id."""
    rows = reference_run.rows
    assert len(rows) == N * 3
    assert [(r["sample"], r["design"]) for r in rows] == [(i, n) for i in range(N) for n in ("pp", "pp_output_ism", "pp_unstable")]
    s = {x.design: x for x in reference_run.summaries()}
    assert s["pp_unstable"].failures == N and s["pp_unstable"].failure_ids == tuple(range(N))
    assert s["pp"].failures == 0 and s["pp_output_ism"].failures == 0
    assert all(r["divergence_reason"] for r in rows if r["diverged"])
    assert reference_run.ranking()[-1].design == "pp_unstable"


def test_same_table_with_two_workers(reference_run, small_study, cache, tmp_path):
    """Same seed, same table, with 2 local worker processes (tasks of 1 sample)."""
    run_campaign(small_study, N, tmp_path, seed=7, workers=2, samples_per_task=1, cache_dir=cache)
    assert _table(tmp_path) == _table(reference_run.directory)


def test_dask_local_cluster_gives_the_local_rows(reference_run, small_study, cache, tmp_path):
    """A Dask LocalCluster on loopback with two workers, reached through its address."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        run_campaign(small_study, N, tmp_path, seed=7, scheduler=cluster.scheduler_address,
                     samples_per_task=1, cache_dir=cache)
    assert _table(tmp_path) == _table(reference_run.directory)


def test_killed_campaign_resumes_to_the_same_rows(small_study, cache, tmp_path):
    """Kill the CLI half-way (SIGKILL), start it again: exactly the rows of an uninterrupted
    run. A partly written last line is dropped on resume."""
    n = 30
    whole = run_campaign(small_study, n, tmp_path / "whole", seed=7, workers=1, cache_dir=cache)
    out = tmp_path / "killed"
    env = dict(os.environ, WORKBENCH_CACHE=str(cache))
    cmd = [sys.executable, "-m", "workbench.cli", "montecarlo", str(small_study), "--samples", str(n),
           "--seed", "7", "--workers", "1", "--samples-per-task", "1", "-o", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = out / "samples.csv"
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            if results.exists() and len(results.read_text().splitlines()) >= 1 + 4:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    partial = results.read_text().splitlines()
    assert 1 + 4 <= len(partial) < 1 + 3 * n, "the campaign was not interrupted half-way"
    with results.open("a") as fh:  # a row cut in the middle of writing
        fh.write("29,pp,0.12")
    import workbench.campaign.run as mc

    real_sort = mc.write_sorted
    try:  # look at the appended file itself, before the final sorted rewrite hides it
        mc.write_sorted = lambda *a, **k: None
        run_campaign(small_study, n, out, seed=7, workers=1, cache_dir=cache)
    finally:
        mc.write_sorted = real_sort
    lines = results.read_text().splitlines()
    assert len(lines) == 1 + 3 * n and all(len(next(csv.reader([ln]))) == len(lines[0].split(",")) for ln in lines)
    run_campaign(small_study, n, out, seed=7, workers=1, cache_dir=cache)
    assert _table(out) == _table(whole.directory)


def _perturbed_airframe_file(tmp: Path, factors: dict) -> Path:
    """The sample's airframe written by hand: models/jiang2019.yaml read as plain YAML and
    its numbers scaled by the drawn factors (not through draw_sample's dict)."""
    raw = yaml.safe_load((ROOT / "models" / "jiang2019.yaml").read_text())
    raw["name"] = "jiang2019_perturbed"
    raw["mass"] = float(raw["mass"] * factors["mass"])
    for k, key in enumerate(("Jxx", "Jyy", "Jzz", "Jxz")):
        raw["inertia"][key] = float(raw["inertia"][key] * factors["inertia"][k])
    raw["thrust"]["Z_w"] = float(raw["thrust"]["Z_w"] * factors["Z_w"])
    raw["thrust"]["Z_col"] = float(raw["thrust"]["Z_col"] * factors["Z_col"])
    for key, f in (("omega_coefficient", factors["omega_coefficient"]), ("control_matrix", factors["control_matrix"])):
        raw["rotor"][key] = [[float(v * f[i][j]) for j, v in enumerate(row)] for i, row in enumerate(raw["rotor"][key])]
    raw["flapping"]["tau_f"] = float(raw["flapping"]["tau_f"] * factors["tau_f"])
    path = tmp / "perturbed.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def _fly(design, airframe, scenario):
    """A non-parametric loop (the airframe's numbers baked in), CasADi VM rollout (no C)."""
    return ClosedLoop.for_scenario(design, scenario, airframe=airframe).run(scenario, backend="vm")


def _rms_and_max(res) -> tuple[float, float]:
    """Table 2's index from the trajectory with plain numpy (not workbench.metrics)."""
    e = np.linalg.norm(res.x[:, 0:3] - res.ref[:, 0:3], axis=1)
    return float(np.sqrt(np.mean(e**2))), float(np.max(e))


def test_samples_fly_the_perturbed_plant(reference_run, small_study, cache, tmp_path):
    """A campaign row is the run of the *perturbed* plant of its sample.

    Independent side: the sample's airframe written to a YAML file by hand from the drawn
    factors, loaded, and flown by a non-parametric ClosedLoop (numbers baked in, VM
    backend) with the sample's Delta (Eq. 37, B_wind = perturbed m x B_WIND_UNIT as the
    module documents) and wind seed; its RMS and max error computed with plain numpy.
    Tolerances: metrics rel 1e-14 (measured 0 to 1.5e-16 over 4 samples x 2 designs:
    compiled C vs CasADi VM), trajectory 1e-12 of each state's range (measured 6e-16 to
    9e-14). The nominal airframe with the same Delta and wind differs by 6e-3 (pp) and
    3e-2 (pp_output_ism) in the RMS of sample 1 and by 0.6 to 1.7 of the range in the
    trajectory, so a campaign (or a re-run) flying the nominal plant fails.
    """
    study = load_study(small_study)
    sid = 1
    sample = draw_sample(study, 7, sid)
    af = load_airframe(_perturbed_airframe_file(tmp_path, sample.factors))
    assert af.mass == pytest.approx(8.2 * sample.factors["mass"], rel=1e-15)
    scenario = dataclasses.replace(study.scenario, seed=sample.wind_seed, uncertainty=sample.delta)
    rows = {r["design"]: r for r in reference_run.rows if r["sample"] == sid}
    with (reference_run.directory / "samples.csv").open(newline="") as fh:  # the raw file, read by csv
        text = [r for r in csv.DictReader(fh) if r["sample"] == str(sid)]
    assert {r["wind_seed"] for r in text} == {str(sample.wind_seed)}
    assert {float(r["mass_factor"]) for r in text} == {sample.factors["mass"]}
    for name in ("pp", "pp_output_ism"):
        design = load_design(DESIGNS / f"{name}.yaml", airframe=study.airframe)  # designed for the nominal
        res = _fly(design, af, scenario)
        nominal = _fly(design, study.airframe, scenario)
        rms, emax = _rms_and_max(res)
        rms_nom, _ = _rms_and_max(nominal)
        row = rows[name]
        assert not row["diverged"] and not res.diverged
        assert row["rms_position_error"] == pytest.approx(rms, rel=1e-14, abs=0)
        assert row["max_position_error"] == pytest.approx(emax, rel=1e-14, abs=0)
        assert abs(rms_nom - rms) > 1e-3 * rms, "the perturbation must be visible in the metric"
        # the re-run of the sample, with its time series: the same trajectory
        rerun = rerun_sample(small_study, 7, sid, designs=[name], cache_dir=cache).entry(name).result
        assert rerun.settings["plant_parameters"]["mass"] == af.mass
        assert rerun.settings["plant_parameters"]["B[0][2]"] == af.control_matrix[0, 2]
        scale = np.max(np.abs(res.x[:, 0:12]), axis=0)
        dev = np.max(np.abs(rerun.x[:, 0:12] - res.x[:, 0:12]), axis=0)
        dev_nom = np.max(np.abs(nominal.x[:, 0:12] - res.x[:, 0:12]), axis=0)
        assert np.all(dev <= 1e-12 * scale), dev / scale
        assert np.max(dev_nom / scale) > 0.1


def test_resume_refuses_another_seed(reference_run, small_study, cache):
    with pytest.raises(ConfigError, match="another study or seed"):
        run_campaign(small_study, N, reference_run.directory, seed=8, workers=1, cache_dir=cache)


def test_worst_sample_reruns_alone(reference_run, small_study, cache):
    """The worst sample of a design re-runs by its id to the same RMS, with time series.

    Wiring only: the re-run and the campaign fly the same parametric loop with the same
    ``Sample.plant()``; that this is the perturbed plant is checked against an independent
    airframe file by :func:`test_samples_fly_the_perturbed_plant`."""
    s = {x.design: x for x in reference_run.summaries()}["pp_output_ism"]
    row = [r for r in reference_run.rows if r["design"] == "pp_output_ism" and r["sample"] == s.worst_sample][0]
    res = rerun_sample(small_study, 7, s.worst_sample, designs=["pp_output_ism"], cache_dir=cache)
    entry = res.entry("pp_output_ism")
    assert entry.metrics.rms_position_error == row["rms_position_error"]
    assert entry.result.x.shape == (2001, 14)


def test_load_campaign_and_report(reference_run, tmp_path):
    from workbench.report import write_robustness_report

    c = load_campaign(reference_run.directory)
    # the other side is the file read by the csv module and converted here, not by _parse
    with (reference_run.directory / "samples.csv").open(newline="") as fh:
        raw = list(csv.DictReader(fh))
    assert c.seed == 7 and len(c.rows) == len(raw) == N * 3
    num = lambda v: None if v == "" else float(v)  # noqa: E731
    for got, text in zip(c.rows, raw):
        assert (got["sample"], got["design"]) == (int(text["sample"]), text["design"])
        assert got["diverged"] is (text["diverged"] == "1") and text["diverged"] in ("0", "1")
        assert got["divergence_reason"] == text["divergence_reason"]
        for k in ("rms_position_error", "max_position_error", "rms_yaw_error", "divergence_time", "mass_factor"):
            assert got[k] == num(text[k]), k  # exact: the file holds repr(float)
        if text["wind_seed"]:
            assert got["wind_seed"] == int(text["wind_seed"])
    index = write_robustness_report(c, tmp_path)
    html = index.read_text()
    for needle in ('id="ranking-table"', 'id="percentile-table"', 'id="failure-table"', 'id="fig-rms-distribution"', "data:image/png;base64,"):
        assert needle in html
    assert "0, 1, 2, 3" in html  # the failing sample ids of pp_unstable


def test_csv_columns(reference_run):
    with (reference_run.directory / "samples.csv").open() as fh:
        header = next(csv.reader(fh))
    assert header[:3] == ["sample", "design", "rms_position_error"]


def test_study_report_gains_robustness_section(reference_run, small_study, tmp_path):
    """`workbench compare --campaign DIR`: the study report includes the robustness section."""
    from workbench.cli import main

    assert main(["compare", str(small_study), "-o", str(tmp_path), "--quiet", "--campaign", str(reference_run.directory)]) == 0
    html = (tmp_path / "index.html").read_text()
    assert 'id="robustness"' in html and 'id="ranking-table"' in html and 'id="fig-rms-distribution"' in html


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--samples", "0"], "samples: expected an integer >= 1"),
        (["--samples", "2", "--workers", "0"], "workers: expected an integer >= 1"),
        (["--samples", "2", "--seed", "-1"], "seed: expected an integer >= 0"),
        (["--samples", "2", "--design", "pp"], "--design selects designs for --rerun"),
        (["--rerun", "-1"], "rerun: expected an integer >= 0"),
        (["--rerun", "0", "--samples", "3"], "expected no --samples"),
    ],
)
def test_cli_bad_arguments_are_one_line(small_study, tmp_path, capsys, argv, words):
    """Bad campaign arguments: exit 2, one line, and nothing written to the directory."""
    from workbench.cli import main

    out = tmp_path / "mc"
    assert main(["montecarlo", str(small_study), "-o", str(out), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err
    assert not (out / "campaign.json").exists()


def test_rerun_into_campaign_directory_uses_its_seed(reference_run, small_study, capsys):
    """`--rerun ID -o CAMPAIGN_DIR`: the campaign's seed, the report in DIR/rerun_ID."""
    from workbench.cli import main

    d = reference_run.directory
    assert main(["montecarlo", str(small_study), "--rerun", "1", "--design", "pp", "-o", str(d), "--quiet"]) == 0
    assert "(seed 7)" in capsys.readouterr().out
    assert (d / "rerun_1" / "index.html").exists() and (d / "samples.csv").exists()
    assert main(["montecarlo", str(small_study), "--rerun", "1", "--seed", "3", "-o", str(d), "--quiet"]) == 2
