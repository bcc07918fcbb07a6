"""Monte Carlo campaigns (issue: robustness campaigns on local cores or a Dask cluster).

Sources: the issue's requirements (same seed same table whatever the workers or the
scheduler; a killed and restarted campaign ends with the rows of an uninterrupted one;
a Dask LocalCluster on loopback gives the local rows; divergences are failures with their
sample ids); the paper's description of Delta (uniform on (-0.5, 0.5), Sec. 4).
"""

from __future__ import annotations

import csv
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
from workbench.errors import ConfigError
from workbench.montecarlo import draw_sample, load_campaign, rerun_sample, run_campaign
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
    import workbench.montecarlo as mc

    real_sort = mc._write_sorted
    try:  # look at the appended file itself, before the final sorted rewrite hides it
        mc._write_sorted = lambda *a, **k: None
        run_campaign(small_study, n, out, seed=7, workers=1, cache_dir=cache)
    finally:
        mc._write_sorted = real_sort
    lines = results.read_text().splitlines()
    assert len(lines) == 1 + 3 * n and all(len(next(csv.reader([ln]))) == len(lines[0].split(",")) for ln in lines)
    run_campaign(small_study, n, out, seed=7, workers=1, cache_dir=cache)
    assert _table(out) == _table(whole.directory)


def test_resume_refuses_another_seed(reference_run, small_study, cache):
    with pytest.raises(ConfigError, match="another study or seed"):
        run_campaign(small_study, N, reference_run.directory, seed=8, workers=1, cache_dir=cache)


def test_worst_sample_reruns_alone(reference_run, small_study, cache):
    """The worst sample of a design re-runs by its id to the same RMS, with time series."""
    s = {x.design: x for x in reference_run.summaries()}["pp_output_ism"]
    row = [r for r in reference_run.rows if r["design"] == "pp_output_ism" and r["sample"] == s.worst_sample][0]
    res = rerun_sample(small_study, 7, s.worst_sample, designs=["pp_output_ism"], cache_dir=cache)
    entry = res.entry("pp_output_ism")
    assert entry.metrics.rms_position_error == row["rms_position_error"]
    assert entry.result.x.shape == (2001, 14)


def test_load_campaign_and_report(reference_run, tmp_path):
    from workbench.report.robustness import write_robustness_report

    c = load_campaign(reference_run.directory)
    assert [repr(r) for r in c.rows] == [repr(r) for r in reference_run.rows] and c.seed == 7  # repr: nan == nan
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
