"""What ``workbench tune`` writes: the tuned design file, ``tune.json`` and the HTML report.

* ``<design>_tuned.yaml``: the original design file's structure with the tuned gains (and the
  C_d used) in place, its airframe path rewritten relative to the output directory, and a
  comment block that states the objective, the constraints and their margins at the optimum,
  the C_d used, the optimiser and its seed, the number of evaluations, and the metrics before
  and after. ``workbench verify`` passes it (the tuner ran the whole of ``verify`` on it).
* ``tune.json``: the same as data.
* ``tune_report.html``: the convergence plot (best so far and the generation's best and median
  objective per generation), the metrics before and after, the position and yaw errors of the
  nominal scenario before and after, and each constraint's margin at the optimum next to its
  requirement.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..config import write_text_atomic
from ..errors import ConfigError
from .nominal import apply_nominal, nominal_names
from .problem import REFERENCE_RATE

__all__ = ["tuned_spec", "write_outputs"]


def _set_gains(channel: dict, names: tuple[str, ...], values: np.ndarray, prefix: str) -> None:
    law = channel.get("ism", {}).get("law")
    if law is None:
        return
    picked = {n[len(prefix) + 1 :]: float(v) for n, v in zip(names, values, strict=True) if n.startswith(prefix + ".")}
    if not picked:
        return
    for key in ("alpha", "beta"):
        idx = sorted((int(k[len(key) + 1 : -1]), v) for k, v in picked.items() if k.startswith(key + "["))
        if idx:
            law[key] = [v for _, v in idx] if len(idx) > 1 else idx[0][1]
    for key in ("rho", "epsilon"):
        if key in picked:
            law[key] = picked[key]


def tuned_spec(design_file: str | os.PathLike, names, values, *, out_dir, airframe_source, cd_used=None) -> dict:
    """The design file's mapping with ``values`` in place (module docstring)."""
    src = Path(design_file)
    try:
        spec = yaml.safe_load(src.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"cannot read the design file: {exc}", file=str(src)) from exc
    spec["name"] = f"{spec['name']}_tuned"
    desc = spec.get("description") or ""
    knobs = nominal_names(names)  # --nominal: the poles or LQR weights too
    spec["description"] = (desc + "; " if desc else "") + "sliding-law gains " + (
        "and nominal " + ("poles" if any(".poles[" in n for n in knobs) else "weights") + " " if knobs else "") + (
        "tuned by workbench tune")
    spec = apply_nominal(spec, names, values)
    if airframe_source:
        spec["airframe"] = os.path.relpath(Path(airframe_source).resolve(), Path(out_dir).resolve())
    for prefix in ("position", "yaw"):
        ch = spec.get(prefix) or {}
        _set_gains(ch, tuple(names), np.asarray(values, dtype=float), prefix)
        if cd_used is not None and "ism" in ch and ch["ism"].get("law", {}).get("type") == "second_order":
            cd = cd_used[prefix] if isinstance(cd_used, dict) else cd_used
            ch["ism"]["disturbance_rate_bound"] = float(cd)
    return spec


def _fmt(v, digits=4) -> str:
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if not math.isfinite(v):
        return str(v)
    return f"{v:.{digits}g}"


def _comment(settings, problem, values, ev, outcome, cd_used, measured) -> str:
    w = settings.weights
    lines = [
        f"Tuned by workbench tune from {Path(settings.design).name} in the study {Path(settings.study).name}.",
        f"Objective (minimised): mean over the nominal scenario and {settings.n_samples} Monte Carlo draw(s) of",
        f"  J = e_P + {w.yaw:g} m/rad * e_psi + {w.actuation:g} m * sum_j rms_rate_j / R_j",
        f"  (windowed RMS position and yaw errors; R_j the servo rate limit, else {REFERENCE_RATE:g} rad/s).",
        "Hard constraints of every candidate: Theorem 1 with C_d and a margin "
        f"(alpha - beta^2/2 - ||(G B_d)_i|| C_d > {settings.margin:g}), the layer loop gain < 2, "
        "no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.",
    ]
    if isinstance(cd_used, dict):
        lines.append("C_d used: " + ", ".join(f"{k} {v:.4g}" for k, v in sorted(cd_used.items())))
    elif cd_used is not None:
        lines.append(f"C_d used: {float(cd_used):.4g}")
    else:
        cd = problem.admissibility(values).disturbance_rate_bound  # the design's, per channel
        lines.append("C_d used: the design's disturbance_rate_bound: " + ", ".join(f"{k} {v:.4g}" for k, v in sorted(cd.items())))
    if measured is not None and hasattr(measured, "to_text"):
        lines += ["C_d measured in the study (design's own gains): " + ln for ln in measured.to_text().splitlines()]
    r = outcome.result if outcome is not None else None
    if r is not None:
        lines.append(f"Optimiser: {getattr(r, 'optimizer', 'CMA-ES')}, seed {settings.seed}, "
                     f"{r.n_evaluations} evaluations (budget {settings.budget}), stop: {getattr(r, 'stop_reason', '-')}.")
    if outcome is not None:
        before = outcome.initial_evaluation
        lines.append("Before (the design's gains): " + _terms_text(before))
    if ev is not None:
        lines.append("After (these gains):         " + _terms_text(ev.info if hasattr(ev, "info") else ev))
    knobs = nominal_names(problem.names)
    lines.append("Gains: " + ", ".join(f"{n} = {v:.6g}" for n, v in zip(problem.names, values, strict=True)
                                       if n not in knobs))
    if knobs:  # --nominal
        lines.append("The nominal was tuned too (--nominal" + ("; a pole knob is the magnitude, pole i = -value"
                                                            if any(".poles[" in n for n in knobs) else "") + "): "
                     + ", ".join(f"{n} = {v:.6g} (was {v0:.6g})" for n, v, v0 in
                                 zip(problem.names, values, problem.initial, strict=True) if n in knobs))
    if outcome is not None and outcome.verification is not None:
        v = outcome.verification
        lines.append(f"workbench verify in the study's scenario: {'PASS' if v.passed else 'FAIL'} "
                     f"({sum(1 for c in v.checks if c.passed)} of {len(v.checks)} checks pass)")
    return "\n".join("# " + ln for ln in lines) + "\n"


def _terms_text(ev: dict) -> str:
    if not ev:
        return "-"
    t = ev.get("terms") or {}
    state = "feasible" if ev.get("feasible") else f"infeasible at {ev.get('stage')}"
    return (f"J {_fmt(ev.get('objective'))}, e_P {_fmt(t.get('e_P'))} m, e_psi {_fmt(t.get('e_psi'))} rad, "
            f"usage {_fmt(t.get('usage'))} ({state})")


def write_outputs(problem, settings, values, ev, out_dir, *, outcome=None, draft=False, cd_used=None,
                  measured=None) -> dict[str, Path]:
    """Write the tuned design (and, unless ``draft``, ``tune.json`` and the report)."""
    out = Path(out_dir)
    files: dict[str, Path] = {}
    stem = Path(settings.design).stem
    # a draft (a candidate on its way through verify) never takes the result's name
    design_path = out / "state" / "candidate.yaml" if draft else out / f"{stem}_tuned.yaml"
    if not draft and values is None and design_path.exists():
        design_path.unlink()  # no verified candidate: no tuned design, not even an old one
    if values is not None:
        spec = tuned_spec(settings.design, problem.names, values, out_dir=design_path.parent,
                          airframe_source=problem.study.airframe.source, cd_used=cd_used)
        text = _comment(settings, problem, values, ev, outcome, cd_used, measured) + yaml.safe_dump(
            spec, sort_keys=False, default_flow_style=None)
        write_text_atomic(design_path, text)
        files["design"] = design_path
    if draft:
        return files
    data = _summary(problem, settings, values, ev, outcome, cd_used, out)
    write_text_atomic(out / "tune.json", json.dumps(data, indent=1, default=_default) + "\n")
    files["json"] = out / "tune.json"
    write_text_atomic(out / "tune_report.html", _report_html(problem, settings, values, outcome, data))
    files["report"] = out / "tune_report.html"
    return files


def _default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    return str(o)


def _relative(path: str, out_dir) -> str:
    try:
        return os.path.relpath(Path(path).resolve(), Path(out_dir).resolve())
    except ValueError:  # another drive (Windows)
        return Path(path).name


def _summary(problem, settings, values, ev, outcome, cd_used, out_dir) -> dict[str, Any]:
    r = outcome.result if outcome is not None else None
    adm = problem.admissibility(values) if values is not None else None
    fp = settings.fingerprint()
    for key in ("design", "study"):  # relative to the output directory: no machine's path in the record
        fp[key] = _relative(fp[key], out_dir)
    return {
        "design": fp["design"], "study": fp["study"], "settings": fp,
        "names": list(problem.names), "initial": problem.initial.tolist(),
        "tuned": None if values is None else np.asarray(values).tolist(),
        "before": None if outcome is None else outcome.initial_evaluation,
        "after": None if ev is None else ev.info,
        "disturbance_rate_bound": cd_used if not isinstance(cd_used, tuple) else dict(cd_used),
        "disturbance_rate_measured": None if outcome is None or outcome.disturbance_rate is None
        else (outcome.disturbance_rate.to_dict() if hasattr(outcome.disturbance_rate, "to_dict") else str(outcome.disturbance_rate)),
        "constraints_at_optimum": None if adm is None else [
            {"name": c.name, "value": c.value, "requirement": c.requirement, "passed": c.passed,
             "detail": getattr(c, "detail", "")} for c in adm.checks],
        "verification": None if outcome is None or outcome.verification is None else outcome.verification.to_dict(),
        "rejected_by_verify": [] if outcome is None else outcome.rejected,
        "optimizer": None if r is None else {"name": getattr(r, "optimizer", "CMA-ES"), "seed": settings.seed,
                                              "evaluations": r.n_evaluations,
                                              "stop_reason": getattr(r, "stop_reason", None)},
        "history": None if r is None else r.history,
        "seconds": None if outcome is None else outcome.seconds,
        "ok": bool(outcome.ok) if outcome is not None else False,
    }


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _figures(problem, values, history) -> list[tuple[str, str]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    if history:
        gens = [h.get("generation") for h in history]
        fig, ax = plt.subplots(figsize=(7, 3.2))
        for key, label in (("best_so_far", "best so far"), ("generation_best", "generation best"),
                           ("generation_median", "generation median")):
            ys = [h.get(key) for h in history]
            ys = [y if isinstance(y, (int, float)) and math.isfinite(y) else np.nan for y in ys]
            ax.plot(gens, ys, marker="." if key != "best_so_far" else None, label=label)
        ax.set_yscale("log")
        ax.set_xlabel("generation")
        ax.set_ylabel("objective J")
        ax.legend()
        ax.grid(True, alpha=0.3)
        figs.append(("Convergence", _png(fig)))
        plt.close(fig)
    if values is not None:
        case = problem.cases[0]
        fig, axs = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
        for label, g in (("design's gains", problem.initial), ("tuned gains", values)):
            res, _ = problem.simulate(g, case)
            n = res.valid_samples
            axs[0].plot(res.t[:n], np.linalg.norm(res.position_error[:n], axis=1), label=label, lw=0.8)
            axs[1].plot(res.t[:n], np.asarray(res.yaw_error)[:n], label=label, lw=0.8)
        axs[0].set_ylabel("|e_P| (m)")
        axs[0].set_yscale("log")
        axs[1].set_ylabel("e_psi (rad)")
        axs[1].set_xlabel("t (s)")
        axs[0].legend()
        for a in axs:
            a.grid(True, alpha=0.3)
        figs.append(("Nominal scenario: errors before and after", _png(fig)))
        plt.close(fig)
    return figs


def _report_html(problem, settings, values, outcome, data) -> str:
    esc = html.escape
    rows_metrics = ""
    for label, ev in (("design's gains", data["before"]), ("tuned gains", data["after"])):
        if not ev:
            continue
        t = ev.get("terms") or {}
        rows_metrics += (f"<tr><td>{esc(label)}</td><td>{_fmt(ev.get('objective'))}</td><td>{_fmt(t.get('e_P'))}</td>"
                         f"<td>{_fmt(t.get('e_psi'))}</td><td>{_fmt(t.get('usage'))}</td>"
                         f"<td>{'yes' if ev.get('feasible') else esc(str(ev.get('stage')))}</td></tr>")
    rows_gains = "".join(
        f"<tr><td>{esc(n)}</td><td>{_fmt(a, 6)}</td><td>{_fmt(b, 6)}</td></tr>"
        for n, a, b in zip(problem.names, problem.initial, values if values is not None else [None] * len(problem.names),
                           strict=True))
    rows_cons = "".join(
        f"<tr class='{'pass' if c['passed'] else 'fail'}'><td>{esc(c['name'])}</td><td>{_fmt(c['value'])}</td>"
        f"<td>{esc(str(c['requirement']))}</td><td>{'pass' if c['passed'] else 'FAIL'}</td><td>{esc(c.get('detail') or '')}</td></tr>"
        for c in (data["constraints_at_optimum"] or []))
    ver = outcome.verification if outcome is not None else None
    rows_ver = ""
    if ver is not None:
        for c in ver.checks:
            state = "info" if c.passed is None else ("pass" if c.passed else "FAIL")
            rows_ver += (f"<tr class='{state.lower()}'><td>{esc(str(c.channel))}</td><td>{esc(c.name)}</td>"
                         f"<td>{_fmt(c.value)}</td><td>{esc(str(c.threshold))}</td><td>{state}</td></tr>")
    figs = "".join(f"<h2>{esc(t)}</h2><img alt='{esc(t)}' src='{src}'>" for t, src in
                   _figures(problem, values, data.get("history")))
    opt = data.get("optimizer") or {}
    verdict = ("<p class='pass'>Tuned design written and verified.</p>" if data["ok"] else
               "<p class='fail'>No candidate was both feasible and passed verify: no tuned design is claimed.</p>")
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>workbench tune: {esc(problem.design.name)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;}} table{{border-collapse:collapse;margin:1em 0}}
td,th{{border:1px solid #bbb;padding:.25em .5em;text-align:right}} td:first-child{{text-align:left}}
.fail{{color:#a00}} .pass{{color:#060}} img{{max-width:100%}}</style></head><body>
<h1>Tuning of {esc(problem.design.name)}</h1>
<p>Study {esc(Path(settings.study).name)}; nominal scenario and {settings.n_samples} Monte Carlo draw(s);
optimiser {esc(str(opt.get('name', '-')))}, seed {settings.seed}, {opt.get('evaluations', '-')} evaluations
(budget {settings.budget}), stop: {esc(str(opt.get('stop_reason', '-')))}.</p>
{verdict}
<h2>Metrics before and after</h2>
<table><tr><th>gains</th><th>J</th><th>e_P (m)</th><th>e_psi (rad)</th><th>actuator usage</th><th>feasible</th></tr>{rows_metrics}</table>
<h2>Gains</h2><table><tr><th>gain</th><th>design</th><th>tuned</th></tr>{rows_gains}</table>
<h2>Constraints at the optimum (analytic, before simulation)</h2>
<table><tr><th>constraint</th><th>value</th><th>requirement</th><th></th><th>detail</th></tr>{rows_cons}</table>
<h2>workbench verify of the tuned design</h2>
<table><tr><th>subsystem</th><th>check</th><th>value</th><th>requirement</th><th></th></tr>{rows_ver}</table>
{figs}
</body></html>
"""
