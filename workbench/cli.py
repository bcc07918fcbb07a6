"""The `workbench` command line: a thin layer over the library.

Every subcommand calls one library function and prints its result object. Errors the
workbench raises on purpose (:class:`~workbench.errors.WorkbenchError`) are printed as one
line on stderr and exit with status 2; nothing prints a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .errors import ConfigError, WorkbenchError

__all__ = ["main"]


def _cmd_inspect(args: argparse.Namespace) -> int:
    from .model.airframe import load_airframe
    from .model.inspection import inspect_airframe

    airframe = load_airframe(args.airframe)
    result = inspect_airframe(airframe, flapping=not args.no_flapping)
    print(result.to_text())
    if args.latex is not None:
        from .model.latex import write_drift_latex

        path = write_drift_latex(airframe, args.latex)
        print(f"\nderived f_Pe and f_psi_e written as LaTeX to {path}")
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    from .design.build import load_design
    from .verification.checks import verify

    if args.study is None:
        result = verify(load_design(args.design))
    else:  # the study's airframe and scenario (its plant settings and sensors), as run_study builds it
        from .study import load_study

        study = load_study(args.study)
        result = verify(load_design(args.design, airframe=study.airframe), study.scenario)
    print(result.to_json() if args.json else result.to_text())
    return 0 if result.passed else 1


def _cmd_compare(args: argparse.Namespace) -> int:
    """Exit 0 every design of every study ran, 1 a design failed (reports written), 2 bad input
    (every study, directory and option checked before anything runs: nothing written)."""
    from tqdm import tqdm

    from .campaign.run import load_campaign
    from .report import compare, compare_side_by_side
    from .study import load_study

    if len(args.output) != len(args.study):
        raise ConfigError(f"-o/--output: expected one report directory per study ({len(args.study)}), "
                          f"found {len(args.output)}")
    if len(args.study) > 1 and args.campaign is not None:
        raise ConfigError("--campaign adds a campaign to the report of one study: expected one study with it")
    if len(args.study) == 1 and args.side_by_side is not None:
        raise ConfigError("--side-by-side shows several studies: expected two or more studies with it")
    studies = [load_study(s) for s in args.study]
    if args.series_every < 1:
        raise ConfigError(f"--series-every: expected an integer >= 1, found {args.series_every}")
    campaign = None if args.campaign is None else load_campaign(args.campaign)
    total = sum(len(s.design_paths) for s in studies)
    with tqdm(total=total, desc="designs", unit="design", disable=args.quiet) as bar:

        def progress(index, total, name, stage):
            bar.set_postfix_str(f"{name}: {stage}")
            if stage in ("done", "failed"):
                bar.update(1)

        if len(studies) == 1:
            comparison = compare(studies[0], args.output[0], campaign=campaign, series_every=args.series_every,
                                 progress=progress)
        else:
            comparison = compare_side_by_side(studies, args.output, side_by_side_dir=args.side_by_side,
                                              series_every=args.series_every, progress=progress)
    if len(studies) == 1:
        print(comparison.to_text())
    else:
        for c in comparison.comparisons:
            print(f"{c.to_text()}\n")
        print(comparison.to_text())
    failures = comparison.failure_summary()
    if failures is not None:  # a design without a result: the report is written, the run is not a success
        print(f"error: {failures}", file=sys.stderr)
        return 1
    return 0


def _cmd_codegen(args: argparse.Namespace) -> int:
    from .codegen import build_c, generate_c
    from .design.build import load_design

    scenario, window, label = None, None, None
    if args.study is not None:
        from .study import load_study

        study = load_study(args.study)
        design = load_design(args.design, airframe=study.airframe)
        scenario, window, label = study.scenario, study.window_start, f"the study {study.name}"
    else:
        design = load_design(args.design)
    if args.precision == "single" and scenario is None:
        from .simulation import Scenario

        scenario, label = Scenario(), "the paper scenario (Sec. 4: Eq. (39) figure-8, wind, Eq. (37) uncertainty, 30 s)"
    result = generate_c(design, args.output, name=args.name, precision=args.precision)
    if args.precision == "single":
        from .codegen.emit import attach_precision
        from .codegen.precision import measure_precision

        report = measure_precision(design, scenario, window_start=window, label=label,
                                   closed_loop=not args.replay_only)
        result = attach_precision(result, report)
        print(report.to_text())
    for role, path in sorted(result.files.items()):
        print(f"{role:14s} {path}")
    if args.build:
        print(f"{'library':14s} {build_c(args.output)}")
    if args.cross:
        from .codegen.cross import cross_build

        print(cross_build(args.output).to_text())
    return 0


def _cmd_pil(args: argparse.Namespace) -> int:
    """Exit 0 the target's outputs equal the host controller's, 1 they differ (report written),
    2 bad input or a tool missing or failing (one line on stderr)."""
    import dataclasses
    import json

    from .codegen.pil import run_pil
    from .design.build import load_design
    from .study import load_study

    study = load_study(args.study)
    design = load_design(args.design, airframe=study.airframe)
    scenario = study.scenario
    if args.samples is not None:
        available = scenario.n_steps(design.sample_time)
        if not 1 <= args.samples <= available:
            raise ConfigError(f"--samples: expected 1 to {available} (the study's samples), found {args.samples}")
        scenario = dataclasses.replace(scenario, duration=args.samples * design.sample_time)
    out = args.output if args.output is not None else Path(f"pil_{design.name}")
    report = run_pil(design, scenario, out, precision=args.precision, n_samples=args.samples)
    print(json.dumps(report.to_dict(), indent=2, sort_keys=True) if args.json else report.to_text())
    if not args.json:
        print(f"\nreport: {out / 'pil_report.md'}")
    return 0 if report.equal else 1


def _cmd_tune(args: argparse.Namespace) -> int:
    """Exit 0 a tuned design was written and passes verify, 1 no candidate was feasible and
    verified (the report says why), 2 bad input, 130 Ctrl-C (the state is kept: --resume)."""
    from .tuning.problem import Weights
    from .tuning.run import TuningSettings, tune_design

    cd = args.disturbance_rate_bound
    if cd not in ("design", "measured"):
        try:
            cd = float(cd)
        except ValueError:
            raise ConfigError(f"--disturbance-rate-bound: expected design, measured or a number, found {cd!r}") from None
        if not (cd > 0 and cd < float("inf")):
            raise ConfigError(f"--disturbance-rate-bound: expected a positive number, found {cd!r}")
    for name in ("samples", "budget"):
        v = getattr(args, name)
        if v is not None and v < (0 if name == "samples" else 1):
            raise ConfigError(f"--{name}: expected {'>= 0' if name == 'samples' else '>= 1'}, found {v}")
    settings = TuningSettings(
        design=str(args.design.resolve()), study=str(args.study.resolve()), n_samples=args.samples, seed=args.seed,
        budget=args.budget, disturbance_rate_bound=cd, margin=args.margin,
        weights=Weights(yaw=args.yaw_weight, actuation=args.actuation_weight), popsize=args.popsize,
        nominal=args.nominal,
    )
    try:
        outcome = tune_design(settings, args.output, workers=args.workers, scheduler=args.scheduler,
                              resume=args.resume, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"error: interrupted; the evaluations so far are kept in {args.output / 'state'}: "
              "run the same command with --resume to continue", file=sys.stderr)
        return 130
    for role, path in sorted(outcome.files.items()):
        print(f"{role:8s} {path}")
    if not outcome.ok:
        print("error: no candidate was both feasible and passed verify; see the report", file=sys.stderr)
        return 1
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    """Identify, then write the airframe (-o), <stem>.identify.json and the report. Exit 0
    written (parameters the logs do not determine are warned about on stderr), 1 the
    estimation failed (nothing written), 2 bad input (nothing written)."""
    from .errors import IdentificationError
    from .identification.parameters import resolve_free
    from .identification.readers import read_log
    from .identification.run import IdentificationSettings, identify
    from .model.airframe import load_airframe
    from .report.identification import write_identification

    if args.output.suffix not in (".yaml", ".yml"):
        raise ConfigError(f"expected an airframe file name ending in .yaml, found {args.output.name!r}", key="-o")
    free = None if not args.free else [k for group in args.free for k in group]
    settings = IdentificationSettings(free=free, validation=args.validation, interval=args.interval,
                                      window=args.window, substeps=args.substeps, workers=args.workers,
                                      level=args.level)
    resolve_free(settings.free)  # a bad key is named before any log is read
    airframe = load_airframe(args.airframe)
    logs = [read_log(p, format=args.format, ulog_mapping=args.ulog_mapping) for p in args.logs]
    for log in logs:
        for note in log.notes:
            print(f"note: {log.source}: {note}", file=sys.stderr)
    say = (lambda stage: None) if args.quiet else (lambda stage: print(f"... {stage}", file=sys.stderr))
    try:
        result = identify(logs, airframe, settings, progress=say)
    except IdentificationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    files = write_identification(result, args.output, report_dir=args.report)
    level = f"{100 * result.uncertainty.level:g} %"
    print(f"{'parameter':34s} {'estimate':>14s} {'+- ' + level:>12s} {'initial':>12s}")
    for row in result.rows():
        half = row["upper"] - row["estimate"]
        print(f"{row['key']:34s} {row['estimate']:14.6g} {half:12.3g} {row['initial']:12.6g}"
              f"{'' if row['determined'] else '  not determined'}")
    for line in result.warnings:
        print(f"warning: {line}", file=sys.stderr)
    for role, path in files.items():
        print(f"{role:8s} {path}")
    return 0


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    """Exit 0 done, 1 runs could not be made (failed rows, named worker and cause; a
    resume runs them), 2 bad input (nothing written), 130 Ctrl-C (rows kept, resumable)."""
    from .campaign.manifest import check_campaign_directory
    from .campaign.rows import RESULTS
    from .campaign.run import CampaignFailed, campaign_samples, rerun_sample, run_campaign

    manifest = check_campaign_directory(args.output, RESULTS)  # before anything is written
    if args.rerun is not None:
        from .report import write_study_report

        if args.samples is not None:
            raise ConfigError("--rerun re-runs one sample: expected no --samples with it")
        seed = args.seed
        samples = None
        if manifest is not None:  # a campaign directory: its seed, its samples, and the report beside it
            if seed is not None and seed != manifest.seed:
                raise ConfigError(f"the campaign in this directory has seed {manifest.seed}, found --seed {seed}",
                                  file=str(args.output))
            seed = manifest.seed
            samples = campaign_samples(args.output)
        seed = 0 if seed is None else seed
        result = rerun_sample(args.study, seed, args.rerun, designs=args.design or None, samples=samples)
        report = write_study_report(result, args.output / f"rerun_{args.rerun}")
        print(result.to_text())
        print(f"\nsample {args.rerun} (seed {seed}) re-run alone; report: {report.index}")
        return 0
    if args.design:
        raise ConfigError("--design selects designs for --rerun; a campaign runs every design of the study")
    if args.samples is None:
        raise ConfigError("--samples N is required (or --rerun ID to re-run one sample)")
    if args.scheduler is not None and args.workers is not None:
        raise ConfigError("--workers sets local worker processes: expected no --workers with --scheduler")
    from .report.robustness import write_robustness_report

    try:
        campaign = run_campaign(
            args.study, args.samples, args.output, seed=0 if args.seed is None else args.seed, workers=args.workers,
            scheduler=args.scheduler, progress=not args.quiet, samples_per_task=args.samples_per_task,
            ship=not args.no_ship, max_rows=args.max_rows or None,
        )
    except CampaignFailed as exc:
        print(f"error: campaign incomplete: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"error: interrupted; the rows made so far are kept in {args.output / RESULTS}: "
              "run the same command again to resume", file=sys.stderr)
        return 130
    index = write_robustness_report(campaign)
    print(campaign.to_text())
    print(f"\nrows: {campaign.directory / 'samples.csv'}\nreport: {index}")
    return 0


def _cmd_excite(args: argparse.Namespace) -> int:
    """Write OUT/excitation.csv and its settings (OUT/excitation.json); with --study also
    OUT/<stem>_excite.yaml, the study at hover in zero wind flying them. Exit 0 written, 2 bad
    input (checked before anything is written: existing outputs are left as they were)."""
    import os
    import tempfile

    import yaml

    from .config import write_text_atomic
    from .identification.excitation import excitation_sequence
    from .model.airframe import load_airframe
    from .study.loading import excitation_study, study_sample_time

    airframe = load_airframe(args.airframe)
    try:
        amplitude = None if args.amplitude is None else float(args.amplitude) if "=" not in args.amplitude else {
            k.strip(): float(v) for k, v in (p.split("=") for p in args.amplitude.split(","))}
    except ValueError:
        raise ConfigError(f"expected a number (rad) or name=rad pairs such as col=0.01,lon=0.02, found "
                          f"{args.amplitude!r}", key="--amplitude") from None
    if not (args.start >= 0 and args.start < float("inf")):
        raise ConfigError(f"expected a number of seconds >= 0, found {args.start!r}", key="--start")
    Ts = args.sample_time if args.sample_time is not None or args.study is None else study_sample_time(args.study)
    try:
        seq = excitation_sequence(airframe, inputs=tuple(n.strip() for n in args.inputs.split(",")), kind=args.kind,
                                  sample_time=0.01 if Ts is None else Ts, amplitude=amplitude)
    except ConfigError as exc:  # named by the option, the airframe said
        what = exc.key or exc.message.split(":")[0].split("[")[0]
        option = {"inputs": "--inputs", "kind": "--kind", "sample_time": "--sample-time", "amplitude": "--amplitude"}
        raise ConfigError(f"{exc.message} (airframe {args.airframe})", key=option.get(what, exc.key)) from None
    made = not args.output.exists()
    args.output.mkdir(parents=True, exist_ok=True)
    copy = None
    if args.study is not None:  # the copy checked against the CSV in a temporary directory, before any write
        with tempfile.TemporaryDirectory() as tmp:
            seq.to_csv(Path(tmp) / "excitation.csv")
            try:
                copy, target = excitation_study(args.study, args.output, Path(tmp) / "excitation.csv", args.start)
            except ConfigError:
                if made:
                    args.output.rmdir()
                raise
    seq.to_csv(args.output / "excitation.csv")
    print(f"{'excitation':12s} {args.output / 'excitation.csv'} ({seq.n_samples} samples, {seq.end:g} s)")
    for name, text in zip(("col", "lon", "lat", "ped"), seq.descriptions):
        print(f"  {name:4s} {text}")
    if copy is not None:
        write_text_atomic(target, f"# Written by workbench excite from {args.study.name}: hover, zero wind, no model "
                          f"error, excitation.csv.\n{yaml.safe_dump(copy, sort_keys=False)}")
        print(f"{'study':12s} {target}")
        if os.path.abspath(args.output / copy["airframe"]) != os.path.abspath(args.airframe):
            print(f"note: the inputs are sized for {args.airframe}; the study flies {copy['airframe']} (from {target})")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="workbench",
        description="Design workbench for flight controllers of small unmanned helicopters.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("inspect", help="parameters, hover trim, hover eigenvalues, relative degrees")
    p.add_argument("airframe", type=Path, help="airframe YAML file (models/*.yaml)")
    p.add_argument("--latex", type=Path, metavar="FILE", help="write the derived f_Pe, f_psi_e as LaTeX")
    p.add_argument("--no-flapping", action="store_true", help="hover Jacobian without Eq. (38)")
    p.set_defaults(func=_cmd_inspect)

    p = sub.add_parser("verify", help="numerical checks of a design (exit 0 all pass, 1 a check fails, 2 bad input)")
    p.add_argument("design", type=Path, help="design YAML file (designs/**.yaml)")
    p.add_argument("--json", action="store_true", help="print the checks as JSON")
    p.add_argument("--study", type=Path, metavar="STUDY", help="judge the loop in this study's airframe and scenario "
                   "(substeps, flapping, uncertainty, sensors) instead of the paper's ideal plant")
    p.set_defaults(func=_cmd_verify)

    p = sub.add_parser("compare", help="simulate the designs of a study and write an HTML report (exit 0 every "
                       "design ran, 1 a design failed to synthesise or simulate, 2 bad input)")
    p.add_argument("study", type=Path, nargs="+", help="study YAML file (designs/**/study.yaml); several: "
                   "the same designs in several worlds, one report each, shown side by side")
    p.add_argument("-o", "--output", type=Path, required=True, action="append", metavar="DIR",
                   help="report directory; one -o per study, in the studies' order")
    p.add_argument("--side-by-side", type=Path, metavar="DIR", help="with several studies: write side_by_side.html "
                   "and side_by_side.csv here (design by design, world beside world; links each report)")
    p.add_argument("--campaign", type=Path, metavar="DIR", help="add the robustness section of a montecarlo campaign directory")
    p.add_argument("--series-every", type=int, default=10, metavar="K", help="keep every K-th sample in the time series files (default 10)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("codegen", help="emit the C99 library of a design's controller")
    p.add_argument("design", type=Path, help="design YAML file")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument("--name", help="C symbol prefix (default: the design's name)")
    p.add_argument("--build", action="store_true", help="also compile the shared library (gcc)")
    p.add_argument("--precision", choices=("double", "single"), default="double",
                   help="C type of every real (default double); single: float throughout, for a single-precision "
                        "FPU (Cortex-M4F); its error against the double controller is measured and stated in README.md")
    p.add_argument("--study", type=Path, metavar="STUDY", help="study YAML: its airframe, and the scenario the single "
                   "precision error is measured in (default: the paper scenario)")
    p.add_argument("--cross", action="store_true", help="also cross-compile the static library for a Cortex-M4F "
                   "(arm-none-eabi-gcc) and print its size, the worst-case stack of <name>_step and its soft-double calls")
    p.add_argument("--replay-only", action="store_true", help="single: measure on replayed inputs only, without the "
                   "closed-loop (software in the loop) run")
    p.set_defaults(func=_cmd_codegen)

    p = sub.add_parser("tune", help="tune a design's sliding-law gains in a study: minimise tracking error under "
                       "Theorem 1, verify and actuation constraints (exit 0 tuned and verified, 1 none feasible, "
                       "2 bad input, 130 interrupted: --resume)")
    p.add_argument("design", type=Path, help="design YAML file (an ISM design)")
    p.add_argument("--study", type=Path, required=True, help="study YAML: its airframe, scenario and perturbations")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="output directory")
    p.add_argument("--samples", type=int, default=0, metavar="N", help="Monte Carlo draws averaged with the nominal "
                   "scenario (default 0; needs the study's montecarlo section)")
    p.add_argument("--budget", type=int, default=200, metavar="EVALS", help="evaluations of the objective (default 200)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="optimiser and draws seed (default 0)")
    p.add_argument("--workers", type=int, metavar="W", help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler; its workers must see the files at the same paths")
    p.add_argument("--resume", action="store_true", help="continue the run kept in DIR/state")
    p.add_argument("--disturbance-rate-bound", default="design", metavar="CD",
                   help="C_d of Theorem 1: design (the file's), measured (what the study produces), or a number")
    p.add_argument("--margin", type=float, default=0.05, help="Theorem 1 must hold with this margin (default 0.05)")
    p.add_argument("--yaw-weight", type=float, default=1.0, help="m per rad of windowed RMS yaw error in J (default 1)")
    p.add_argument("--actuation-weight", type=float, default=1e-3, help="m per unit of actuator usage in J (default 1e-3)")
    p.add_argument("--popsize", type=int, help="CMA-ES population (default: CMA's)")
    p.add_argument("--nominal", action="store_true", help="also tune the nominal design's poles (pole_placement) or "
                   "Q and R (lqr) within x/10 of the file's: each candidate runs verify first, then compiles its loop")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_tune)

    p = sub.add_parser("pil", help="processor in the loop: the generated C on an emulated Cortex-M4F (QEMU mps2-an386) "
                       "against the host controller on a study run's inputs (exit 0 equal, 1 not equal, 2 bad input)")
    p.add_argument("design", type=Path, help="design YAML file")
    p.add_argument("--study", type=Path, required=True, metavar="STUDY", help="study YAML: its airframe, and the "
                   "scenario whose controller inputs are replayed")
    p.add_argument("--precision", choices=("double", "single"), default="double",
                   help="C type of the library (default double); single is judged on the bound it states")
    p.add_argument("-o", "--output", type=Path, metavar="DIR", help="output directory (default pil_<design>)")
    p.add_argument("--samples", type=int, metavar="N", help="the first N samples of the study's run (default: all)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=_cmd_pil)

    p = sub.add_parser("montecarlo", help="robustness campaign over uncertainty, wind and airframe (exit 0 done, "
                       "1 runs could not be made on a worker: run again to resume, 2 bad input, 130 interrupted)")
    p.add_argument("study", type=Path, help="study YAML file (its montecarlo section sets the draws)")
    p.add_argument("--samples", type=int, metavar="N", help="number of samples")
    p.add_argument("--seed", type=int, metavar="S", help="campaign seed (default 0; with --rerun, the campaign's)")
    p.add_argument("--workers", type=int, metavar="W", help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://127.0.0.1:8786; the closed loops "
                   "are built here and shipped: workers need the workbench package, no study files and no compiler")
    p.add_argument("--no-ship", action="store_true", help="every worker loads the study files (same path) and compiles "
                   "its closed loops itself (a C compiler, $CC or gcc, on every worker)")
    p.add_argument("--samples-per-task", type=int, default=4, metavar="K",
                   help="samples per task sent to a worker (default 4: a worker flies them together, one per SIMD lane)")
    p.add_argument("--max-rows", type=int, default=10_000_000, metavar="R",
                   help="refuse a campaign of more rows (samples x designs) than this (default 1e7; 0: no limit)")
    p.add_argument("--rerun", type=int, metavar="ID", help="re-run sample ID alone: full time series and report in DIR/rerun_ID")
    p.add_argument("--design", action="append", metavar="NAME", help="with --rerun: only this design (repeatable)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="campaign directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_montecarlo)

    p = sub.add_parser("identify", help="airframe parameters from flight logs by output error, with 95 %% intervals "
                       "and a validation report (exit 0 written, 1 the estimation failed, 2 bad input)")
    p.add_argument("logs", type=Path, nargs="+", metavar="LOG", help="flight logs: a workbench series CSV, a plain CSV "
                   "or a PX4 ULog (docs/identification.md#log-formats), each with its own initial state")
    p.add_argument("--airframe", type=Path, required=True, metavar="INITIAL", help="initial airframe YAML: starting "
                   "values and every number that is not free")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="identified airframe YAML to write")
    p.add_argument("--free", nargs="+", action="append", metavar="KEY", help="free parameters by key path "
                   "(thrust.Z_w, rotor.control_matrix[0][2], rotor.omega_coefficient, inertia, mass, ...; default "
                   "Z_w, Z_col, A, B, tau_f)")
    p.add_argument("--report", type=Path, metavar="DIR", help="report directory (default <OUT stem>_report)")
    p.add_argument("--validation", type=float, default=0.3, metavar="F", help="fraction of each log (its end) kept for "
                   "validation (default 0.3; 0: none)")
    p.add_argument("--interval", type=float, default=0.5, metavar="S", help="multiple-shooting interval, s (default 0.5)")
    p.add_argument("--window", type=float, default=5.0, metavar="S", help="validation prediction window, s (default 5)")
    p.add_argument("--substeps", type=int, default=1, metavar="N", help="RK4 steps per logged sample (default 1)")
    p.add_argument("--workers", type=int, default=2, metavar="W", help="threads over the shooting intervals (default 2)")
    p.add_argument("--level", type=float, default=0.95, help="confidence level of the intervals (default 0.95)")
    p.add_argument("--format", choices=("series", "plain", "ulog"), help="log format (default: from the file)")
    p.add_argument("--ulog-mapping", type=Path, metavar="FILE", help="YAML overriding the ULog topics, fields and "
                   "input scales (docs/identification.md#log-formats)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_identify)

    p = sub.add_parser("excite", help="identification inputs (3-2-1-1s, frequency sweeps) as a CSV, and a study "
                       "that flies them at hover (exit 0 written, 2 bad input: nothing replaced)")
    p.add_argument("--airframe", type=Path, required=True, help="airframe YAML: amplitudes, pulse widths, bands, limits")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="output directory")
    p.add_argument("--inputs", default="col,lon,lat,ped", help="inputs to excite, in order (default col,lon,lat,ped)")
    p.add_argument("--kind", choices=("3211", "sweep", "both"), default="both", help="manoeuvre per input (default both)")
    p.add_argument("--sample-time", type=float, metavar="TS", help="s (default: the study's, else 0.01)")
    p.add_argument("--amplitude", metavar="A", help="rad, for every input or as col=A,lon=A,... (default: from the "
                   "airframe, docs/excitation.md)")
    p.add_argument("--study", type=Path, metavar="STUDY", help="also write OUT/<stem>_excite.yaml: the study at hover "
                   "in zero wind flying the CSV")
    p.add_argument("--start", type=float, default=2.0, metavar="S", help="s the CSV starts at in that study (default 2)")
    p.set_defaults(func=_cmd_excite)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except WorkbenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an output path that cannot be written
        print(f"error: {ConfigError(str(exc))}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
