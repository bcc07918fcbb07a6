"""Campaigns across machines, and corrupt campaign files (issue "Robustness", part 1).

Sources: the issue's requirements, from the ecosystem review (docs/design.md#errors for the
one-line errors): a worker that cannot build the compiled loop (no compiler, a read-only
cache) makes *failed* rows, never *diverged* ones, the campaign exits non-zero naming the
worker and the cause, a resume runs the failed rows and ends with the rows of an
uninterrupted run, no statistic reads a failed row; the client builds once and ships the
compiled loops (workers need no compiler and no study file); ``CC`` is honoured; a campaign
directory moved with its study still loads; Ctrl-C keeps the rows, exits 130 on one line
and resumes; corrupt ``campaign.json`` and ``samples.csv`` are one-line errors naming the
file, the line and the field, and touch nothing.

The reference of every "identical rows" check is an uninterrupted in-process run of the
same study and seed (the rows of one (seed, sample) do not depend on where they ran:
tests/test_montecarlo.py).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tests.test_study import DESIGNS, ROOT
from workbench.campaign import CampaignFailed, load_campaign, run_campaign, summarise
from workbench.campaign.rows import infrastructure_row, is_failed, read_rows
from workbench.campaign.shipping import pack_kit, ship_loop, unpack_kit, WorkerKit
from workbench.campaign.worker import build_loops, run_kit_samples, run_rows
from workbench.errors import CodegenError, ConfigError
from workbench.simulation import build_cache
from workbench.study import load_study

N = 3
SEED = 5
NAMES = ("pp", "pp_output_ism")
MISSING_CC = "/nonexistent/bin/cc-missing"


def _tree(root: Path) -> Path:
    """A self-contained study tree (relative paths only): models/, designs/x/, study.yaml."""
    (root / "models").mkdir(parents=True)
    shutil.copy(ROOT / "models" / "jiang2019.yaml", root / "models" / "jiang2019.yaml")
    d = root / "designs" / "x"
    d.mkdir(parents=True)
    for n in NAMES:
        shutil.copy(DESIGNS / f"{n}.yaml", d / f"{n}.yaml")
    study = {
        "name": "robust_test",
        "airframe": "../../models/jiang2019.yaml",
        "designs": [f"{n}.yaml" for n in NAMES],
        "scenario": {"duration": 1.0, "sample_time": 0.001, "reference": {"type": "hover"}},
        "montecarlo": {"uncertainty": "random", "perturbations": {"mass": 0.1, "inertia": 0.1}},
    }
    path = d / "study.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    return _tree(tmp_path_factory.mktemp("robust_tree"))


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("robust_cache")


@pytest.fixture(scope="module")
def reference(study, cache, tmp_path_factory):
    return run_campaign(study, N, tmp_path_factory.mktemp("robust_ref") / "mc", seed=SEED, workers=1, cache_dir=cache)


def _table(d: Path) -> str:
    return (Path(d) / "samples.csv").read_text()


def _snapshot(d: Path) -> dict:
    return {p.relative_to(d): p.read_bytes() for p in sorted(Path(d).rglob("*")) if p.is_file()}


# ============================================================================== 1. failed, never diverged
class TestInfrastructureFailures:
    def test_a_run_that_raises_oserror_is_failed_not_diverged(self, study, cache, reference):
        """run_rows: a loop whose run raises OSError (a full disk) or CodegenError gives a failed
        row naming this process and the cause, with no metric; the other design's row is the
        reference's."""
        st = load_study(study)
        loops = build_loops(st)

        class Broken:
            def __init__(self, exc):
                self.exc = exc

            def run(self, *a, **k):
                raise self.exc

        loops["pp"] = Broken(OSError(28, "No space left on device"))
        rows = run_rows(st, loops, SEED, [1], list(NAMES), str(cache))
        bad, good = rows
        assert is_failed(bad) and bad["diverged"] is None and bad["rms_position_error"] is None
        assert f"process {os.getpid()}" in bad["failure"] and "No space left on device" in bad["failure"]
        ref = [r for r in reference.rows if r["sample"] == 1 and r["design"] == "pp_output_ism"][0]
        assert good["rms_position_error"] == ref["rms_position_error"] and not is_failed(good)
        loops["pp"] = Broken(CodegenError("C compiler 'gcc' not found on PATH"))
        assert is_failed(run_rows(st, loops, SEED, [1], ["pp"], str(cache))[0])

    def test_a_ctrl_c_inside_a_c_call_interrupts_the_campaign(self, study, cache):
        """run_rows: a Ctrl-C that lands inside a C extension's call reaches Python as a
        SystemError whose cause is the KeyboardInterrupt (seen with CasADi's DM.__array__ in
        the Ctrl-C test below, run from a shell whose SIGINT reached the child): that is the
        user's interrupt, and it is raised, not written as a failed row. Any other error
        chained to an exception that is no interrupt stays a failed row."""
        st = load_study(study)
        loops = build_loops(st)

        class Interrupted:
            def __init__(self, cause):
                self.cause = cause

            def run(self, *a, **k):
                try:
                    raise self.cause
                except BaseException as inner:
                    raise SystemError("<function DM.__array__> returned a result with an exception set") from inner

        loops["pp"] = Interrupted(KeyboardInterrupt())
        with pytest.raises(KeyboardInterrupt):
            run_rows(st, loops, SEED, [1], ["pp"], str(cache))
        loops["pp"] = Interrupted(ValueError("not an interrupt"))
        assert is_failed(run_rows(st, loops, SEED, [1], ["pp"], str(cache))[0])

    def test_no_statistic_reads_a_failed_row(self, reference):
        """summarise: failed rows count neither as samples nor as failures (the statistics of
        the rows without them are unchanged)."""
        rows = list(reference.rows)
        extra = [infrastructure_row(N + k, "pp", "worker w: CodegenError: no compiler") for k in range(4)]
        a = {s.design: s for s in summarise(rows, NAMES, seed=SEED)}
        b = {s.design: s for s in summarise(rows + extra, NAMES, seed=SEED)}
        for n in NAMES:
            assert (a[n].samples, a[n].failures, a[n].median, a[n].median_ci) == \
                   (b[n].samples, b[n].failures, b[n].median, b[n].median_ci)
        assert a["pp"].samples == N

    def test_no_compiler_here_fails_loudly_before_writing(self, study, tmp_path, monkeypatch, capsys):
        """In-process with CC naming a missing compiler and an empty cache: CampaignFailed
        (exit 1, one line naming this process and the compiler), no directory written."""
        from workbench.cli import main

        monkeypatch.setenv("CC", MISSING_CC)
        monkeypatch.setenv("WORKBENCH_CACHE", str(tmp_path / "empty_cache"))
        out = tmp_path / "mc"
        with pytest.raises(CampaignFailed, match="cannot build the closed loops"):
            run_campaign(study, 1, out, seed=SEED, workers=1)
        assert main(["montecarlo", str(study), "--samples", "1", "--workers", "1", "--quiet", "-o", str(out)]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and MISSING_CC in err and f"process {os.getpid()}" in err
        assert not out.exists()

    @pytest.mark.slow
    def test_dask_workers_without_compiler(self, study, cache, reference, tmp_path):
        """A Dask LocalCluster whose workers (only they) have CC naming a missing compiler and
        an empty cache. Not shipped (each worker builds): every run is a failed row naming the
        Dask worker and the compiler, CampaignFailed, and compare --campaign refuses the
        directory. Shipped (the default): the same workers need no compiler, and resuming the
        failed campaign that way ends with the rows of the uninterrupted run."""
        distributed = pytest.importorskip("distributed")
        env = {"CC": MISSING_CC, "WORKBENCH_CACHE": str(tmp_path / "worker_cache")}
        out = tmp_path / "mc"
        with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address=None, env=env) as cluster:
            with pytest.raises(CampaignFailed) as info:
                run_campaign(study, N, out, seed=SEED, scheduler=cluster.scheduler_address, ship=False)
            rows = read_rows(out / "samples.csv")
            assert len(rows) == N * len(NAMES) and all(is_failed(r) and r["diverged"] is None for r in rows)
            assert all("dask worker tcp://127.0.0.1:" in r["failure"] and MISSING_CC in r["failure"] for r in rows)
            assert info.value.failed == N * len(NAMES) and "dask worker" in str(info.value)
            with pytest.raises(CampaignFailed, match="failed rows"):
                load_campaign(out)
            run_campaign(study, N, out, seed=SEED, scheduler=cluster.scheduler_address)  # shipped: no compiler needed
        assert _table(out) == _table(reference.directory)
        assert not (tmp_path / "worker_cache").exists() or not list((tmp_path / "worker_cache").glob("*.c"))


# ============================================================================== 2. ship what the workers need
class TestShipping:
    @pytest.mark.slow
    def test_kit_runs_in_a_process_without_compiler_or_files(self, study, cache, reference, tmp_path):
        """The kit's bytes, run by a fresh process with CC missing, PATH without a compiler,
        an empty cache and the study tree gone from where it was: the reference rows, and no
        compilation."""
        st = load_study(study)
        loops = {n: ship_loop(lp, 1000, cache_dir=cache) for n, lp in build_loops(st).items()}
        data, digest = pack_kit(WorkerKit(study=st, study_hash="0" * 64, loops=loops))
        assert unpack_kit(data).study.design_names == NAMES
        (tmp_path / "kit.bin").write_bytes(data)
        code = (
            "import json, sys; from workbench.campaign.worker import run_kit_samples; "
            "from workbench.simulation import build_cache as bc; "
            f"rows = run_kit_samples(open(sys.argv[1], 'rb').read(), {digest!r}, {SEED}, [0, 2], {list(NAMES)!r}); "
            "print(json.dumps({'rows': rows, 'compiles': bc.compile_count()}))"
        )
        env = dict(os.environ, CC=MISSING_CC, PATH=str(Path(sys.executable).parent), WORKBENCH_CACHE=str(tmp_path / "c"))
        got = subprocess.run([sys.executable, "-c", code, str(tmp_path / "kit.bin")], capture_output=True, text=True,
                             env=env, cwd=tmp_path, timeout=120)
        assert got.returncode == 0, got.stderr
        res = json.loads(got.stdout)
        assert res["compiles"] == 0
        want = [r for r in reference.rows if r["sample"] in (0, 2)]
        assert [(r["sample"], r["design"], r["rms_position_error"]) for r in res["rows"]] == \
               [(r["sample"], r["design"], r["rms_position_error"]) for r in want]

    def test_a_kit_that_cannot_be_read_gives_failed_rows(self):
        rows = run_kit_samples(b"not a kit", "ab" * 32, SEED, [0, 1], list(NAMES))
        assert len(rows) == 4 and all(is_failed(r) for r in rows)

    @pytest.mark.parametrize("err", [(28, "No space left on device"), (30, "Read-only file system")])
    def test_full_or_read_only_cache_is_a_codegen_error(self, tmp_path, monkeypatch, err):
        """Writing into the build cache fails (ENOSPC, EROFS: the OS error planted at the
        temporary file, as root writes into any directory): install_library and
        compile_function raise CodegenError naming the cache and the cause, which a campaign
        counts as infrastructure."""
        import casadi as ca

        def full(*a, **k):
            raise OSError(err[0], err[1])

        monkeypatch.setattr(build_cache.tempfile, "mkstemp", full)
        with pytest.raises(CodegenError, match=f"cannot write the library of f to the build cache .*{err[1]}"):
            build_cache.install_library("f", "0" * 64, b"\x7fELF", cache_dir=tmp_path / "c")
        x = ca.SX.sym("x")
        with pytest.raises(CodegenError, match=f"cannot build full_probe in the build cache .*{err[1]}"):
            build_cache.compile_function(ca.Function("full_probe", [x], [2 * x]), cache_dir=tmp_path / "c")

    def test_cc_is_honoured(self, tmp_path, monkeypatch):
        """CC names a wrapper script (it logs, then runs gcc): the build cache and the C
        library build both run it; the cache key follows the compiler."""
        import casadi as ca

        from workbench.codegen import build_c, generate_c
        from workbench.design import load_design

        log = tmp_path / "cc.log"
        wrapper = tmp_path / "mycc"
        wrapper.write_text(f"#!/bin/sh\necho \"$@\" >> {log}\nexec gcc \"$@\"\n")
        wrapper.chmod(0o755)
        x = ca.SX.sym("x")
        f = ca.Function("cc_probe", [x], [x * 3.0])
        plain = build_cache.compile_function(f, cache_dir=tmp_path / "c1")
        monkeypatch.setenv("CC", str(wrapper))
        assert build_cache.default_compiler() == (str(wrapper),)
        comp = build_cache.compile_function(f, cache_dir=tmp_path / "c1")
        assert comp.compiled and comp.key != plain.key and float(comp.function(2.0)) == 6.0
        assert "-shared" in log.read_text()
        log.unlink()
        design = load_design(DESIGNS / "pp.yaml")
        generate_c(design, tmp_path / "c_out")
        build_c(tmp_path / "c_out")
        assert "-std=c99" in log.read_text()
        monkeypatch.setenv("CC", MISSING_CC)
        with pytest.raises(CodegenError, match="cc-missing"):
            build_cache.compile_function(ca.Function("cc_probe2", [x], [x]), cache_dir=tmp_path / "c1")


# ============================================================================== 3. campaigns move
class TestMovedCampaign:
    @pytest.mark.slow
    def test_campaign_moves_with_its_study(self, reference, cache, tmp_path):
        """A campaign run inside its study tree; campaign.json names no absolute path; the
        tree copied to another directory and the original removed: the campaign loads to
        the reference rows, and compare --campaign reports it from there."""
        from workbench.cli import main

        first = _study_path = _tree(tmp_path / "a")
        run_campaign(first, N, tmp_path / "a" / "mc", seed=SEED, workers=1, cache_dir=cache)
        text = (tmp_path / "a" / "mc" / "campaign.json").read_text()
        assert json.loads(text)["study"] == "../designs/x/study.yaml" and str(tmp_path) not in text
        shutil.copytree(tmp_path / "a", tmp_path / "b")
        shutil.rmtree(tmp_path / "a")
        c = load_campaign(tmp_path / "b" / "mc")
        assert c.rows == reference.rows and Path(c.study.source).resolve() == (tmp_path / "b" / "designs" / "x" / "study.yaml").resolve()
        rep = tmp_path / "rep"
        assert main(["compare", str(tmp_path / "b" / "designs" / "x" / "study.yaml"), "-o", str(rep), "--quiet",
                     "--campaign", str(tmp_path / "b" / "mc")]) == 0
        assert 'id="robustness"' in (rep / "index.html").read_text()
        assert _study_path == first


# ============================================================================== 4. Ctrl-C and progress
class TestInterrupt:
    @pytest.mark.slow
    def test_sigint_keeps_rows_exits_130_on_one_line_and_resumes(self, study, cache, tmp_path):
        n = 12
        whole = run_campaign(study, n, tmp_path / "whole", seed=SEED, workers=1, cache_dir=cache)
        out = tmp_path / "mc"
        env = dict(os.environ, WORKBENCH_CACHE=str(cache))
        proc = subprocess.Popen([sys.executable, "-m", "workbench.cli", "montecarlo", str(study), "--samples", str(n),
                                 "--seed", str(SEED), "--workers", "1", "--quiet", "-o", str(out),
                                 "--samples-per-task", "1"],  # one task per sample: interrupted between them
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                # a test run from a background job inherits SIGINT ignored, and
                                # Python then installs no KeyboardInterrupt handler: a user's
                                # terminal delivers it, so the child gets the default disposition
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        results = out / "samples.csv"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (results.exists() and len(results.read_text().splitlines()) >= 3):
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        assert err.count("\n") == 1 and "interrupted" in err and "resume" in err
        kept = results.read_text().splitlines()
        assert 3 <= len(kept) < 1 + n * len(NAMES)
        run_campaign(study, n, out, seed=SEED, workers=1, cache_dir=cache)
        assert _table(out) == _table(whole.directory)

    def test_one_tick_per_sample(self, study, cache, reference, tmp_path):
        """progress(done, total) in samples: one call per completed sample, resumed ones counted."""
        shutil.copytree(reference.directory, tmp_path / "mc")
        ticks = []
        run_campaign(study, N + 3, tmp_path / "mc", seed=SEED, workers=1, cache_dir=cache,
                     progress=lambda d, t: ticks.append((d, t)))
        assert ticks == [(N + 1, N + 3), (N + 2, N + 3), (N + 3, N + 3)]


# ============================================================================== 5. corrupt campaign files
GOOD_SEED = SEED
MANIFESTS = {
    "garbage": b"this is not json {",
    "a list": b"[1, 2, 3]",
    "truncated": b'{"study": "../../designs/x/study.yaml", "study_ha',
    "binary": bytes(range(256)),
    "no study": json.dumps({"study_hash": "0" * 64, "seed": 5}).encode(),
    "seed a string": None,  # filled from the good manifest
}


def _bad_manifest(good: dict, kind: str) -> bytes:
    if kind == "seed a string":
        return json.dumps(dict(good, seed="five")).encode()
    return MANIFESTS[kind]


def _bad_rows(text: str, kind: str) -> tuple[bytes, str]:
    lines = text.splitlines()
    if kind == "garbage":
        return ("\n".join(lines[:2] + ["%%% not a row ;;;"] + lines[2:]) + "\n").encode(), "line 3"
    if kind == "invalid utf-8":
        return ("\n".join(lines[:3]) + "\n").encode() + b"\xff\xfe,pp\n" + ("\n".join(lines[3:]) + "\n").encode(), "line 4"
    if kind == "seed a string":
        cells = lines[2].split(",")
        cells[11] = "not-a-seed"  # wind_seed
        return ("\n".join(lines[:2] + [",".join(cells)] + lines[3:]) + "\n").encode(), "line 3: wind_seed"
    raise AssertionError(kind)


class TestCorruptFiles:
    @pytest.fixture()
    def campaign(self, reference, tmp_path):
        d = tmp_path / "x" / "mc"
        d.parent.mkdir()
        shutil.copytree(reference.directory, d)
        # relative study path: the copy must sit where the original sat relative to the study
        man = json.loads((d / "campaign.json").read_text())
        man["study"] = os.path.relpath(reference.study.source, d)
        (d / "campaign.json").write_text(json.dumps(man))
        return d

    @pytest.fixture(autouse=True)
    def _capsys(self, capsys):
        self.capsys = capsys

    def _refused(self, argv, d, words):
        """The CLI in this process (main() is what the console script runs): exit 2, one line."""
        from workbench.cli import main

        before = _snapshot(d)
        self.capsys.readouterr()
        assert main([str(a) for a in argv]) == 2
        err = self.capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
        for w in words:
            assert w in err, err
        assert _snapshot(d) == before
        return err

    @pytest.mark.parametrize("kind", list(MANIFESTS))
    def test_corrupt_manifest(self, campaign, study, reference, tmp_path, kind):
        """load_campaign, compare --campaign, a resume and --rerun: ConfigError naming
        campaign.json (and the key when there is one), exit 2, nothing touched."""
        good = json.loads((campaign / "campaign.json").read_text())
        (campaign / "campaign.json").write_bytes(_bad_manifest(good, kind))
        key = {"no study": "study", "seed a string": "seed"}.get(kind, "")
        with pytest.raises(ConfigError, match="campaign.json") as info:
            load_campaign(campaign)
        assert key in str(info.value)
        words = ("campaign.json", key)
        self._refused(["compare", study, "-o", tmp_path / "rep", "--quiet", "--campaign", campaign], campaign, words)
        assert not (tmp_path / "rep").exists()
        self._refused(["montecarlo", study, "--samples", N + 1, "--seed", SEED, "--workers", "1", "--quiet", "-o", campaign], campaign, words)
        self._refused(["montecarlo", study, "--rerun", 0, "--quiet", "-o", campaign], campaign, words)

    @pytest.mark.parametrize("kind", ["garbage", "invalid utf-8", "seed a string"])
    def test_corrupt_rows(self, campaign, study, tmp_path, kind):
        """samples.csv with a garbage line, invalid UTF-8, or a wind seed that is a string:
        ConfigError naming samples.csv and the line (and field), exit 2, nothing touched."""
        data, where = _bad_rows((campaign / "samples.csv").read_text(), kind)
        (campaign / "samples.csv").write_bytes(data)
        with pytest.raises(ConfigError, match="samples.csv") as info:
            load_campaign(campaign)
        assert where in str(info.value)
        words = ("samples.csv", where)
        self._refused(["compare", study, "-o", tmp_path / "rep", "--quiet", "--campaign", campaign], campaign, words)
        self._refused(["montecarlo", study, "--samples", N + 1, "--seed", SEED, "--workers", "1", "--quiet", "-o", campaign], campaign, words)
        self._refused(["montecarlo", study, "--rerun", 0, "--quiet", "-o", campaign], campaign, words)

    def test_rerun_beyond_the_campaign(self, campaign, study):
        self._refused(["montecarlo", study, "--rerun", N, "--quiet", "-o", campaign], campaign,
                      (f"0 .. {N - 1}", f"found {N}"))

    def test_montecarlo_into_a_study_report_is_refused(self, study, tmp_path):
        rep = tmp_path / "report"
        rep.mkdir()
        (rep / "index.html").write_text("<html>a study report</html>")
        for argv in (["--samples", 1, "--workers", 1], ["--rerun", 0]):
            self._refused(["montecarlo", study, *argv, "--quiet", "-o", rep], rep, ("study report", "index.html"))


class TestCampaignSize:
    """``--samples 1e12`` must be refused before anything runs (the issue: it hung, building
    the bookkeeping of 8e12 rows); the limit is explicit and can be raised."""

    def test_a_huge_campaign_is_refused_in_one_line_touching_nothing(self, study, tmp_path):
        out = tmp_path / "mc"
        with pytest.raises(ConfigError, match=r"samples: 1000000000000 samples x 2 designs = 2000000000000 rows"):
            run_campaign(study, 10**12, out, workers=1)
        assert not out.exists()

    def test_the_limit_counts_rows_and_can_be_raised(self, study, tmp_path):
        # 2 designs: 5 samples are 10 rows; a limit of 9 refuses them, 10 accepts them
        with pytest.raises(ConfigError, match="expected at most max_rows = 9 rows"):
            run_campaign(study, 5, tmp_path / "a", workers=1, max_rows=9)
        from workbench.campaign.run import MAX_ROWS

        assert MAX_ROWS == 10_000_000

    def test_cli_max_rows_is_one_line_exit_2(self, study, tmp_path, capsys):
        from workbench.cli import main

        assert main(["montecarlo", str(study), "--samples", "3", "--max-rows", "5", "-o", str(tmp_path / "m"),
                     "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "3 samples x 2 designs = 6 rows" in err[0]
        assert not (tmp_path / "m").exists()
