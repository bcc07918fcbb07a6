"""Short variants of the committed studies, written for a test (helpers, not tests)."""

from __future__ import annotations

from pathlib import Path

import yaml

JIANG = Path(__file__).resolve().parents[1] / "designs" / "jiang2019"


def short_hover_study(directory: Path, *, duration: float = 4.0, window_start: float = 1.0) -> Path:
    """designs/jiang2019/study_hover.yaml cut to ``duration`` s with its metrics window from
    ``window_start`` s, its paths made absolute, written to ``directory/hover_<duration>s.yaml``."""
    src = JIANG / "study_hover.yaml"
    data = yaml.safe_load(src.read_text(encoding="utf-8"))
    data["airframe"] = str((src.parent / data["airframe"]).resolve())
    data["designs"] = [str((src.parent / x).resolve()) for x in data["designs"]]
    data["scenario"]["duration"] = float(duration)
    data["metrics"]["window_start"] = float(window_start)
    study = Path(directory) / f"hover_{duration:g}s.yaml"
    study.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return study
