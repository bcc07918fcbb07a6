"""Behaviour unchanged by the restructuring: the recorded outputs of tests/golden.py.

Source: the architecture issue: "Before the move, record the demo study's metrics.csv, the
verify --json of every design and the generated C of one design. A test proves they are the
same afterwards: numbers bit-identical, C byte-identical except its version comment."
The record was made by ``python -m tests.golden`` from the code before the move; the
comparison is text-identical with numbers to ``tests.golden.RTOL`` (not bit-identical: the
record must hold on other CPUs; tests/golden.py says why and what was measured).
"""

from __future__ import annotations

import json

import pytest

from tests.golden import (
    C_NOT_COMPARED,
    DESIGNS,
    GOLDEN,
    METRICS_RTOL,
    generated_c,
    metrics_csv,
    number_mismatches,
    verify_json,
)

#: Simulated numbers of this design are compared by tests/test_pinned.py (chaotic: tests/golden.py).
CHAOTIC = "first_order_output_ism"


@pytest.mark.slow
def test_demo_study_metrics_are_unchanged(tmp_path):
    from tests.pinned import demo_study

    got = metrics_csv(demo_study(str(tmp_path / "cache")), tmp_path / "report").splitlines()
    want = (GOLDEN / "metrics.csv").read_text().splitlines()
    assert [ln.split(",")[0] for ln in got] == [ln.split(",")[0] for ln in want]
    for g, w in zip(got, want):
        if g.startswith(CHAOTIC + ","):
            assert g.count(",") == w.count(",")
        else:
            bad = number_mismatches(g, w, rtol=METRICS_RTOL, atol=0.0)
            assert not bad, (g.split(",")[0], bad[:3])


@pytest.mark.parametrize("path", DESIGNS, ids=[p.stem for p in DESIGNS])
def test_verify_json_is_unchanged(path):
    got = json.dumps(verify_json(path), indent=1) + "\n"
    assert not number_mismatches(got, (GOLDEN / "verify" / f"{path.stem}.json").read_text())


def test_generated_c_is_unchanged(tmp_path):
    got = generated_c(tmp_path)
    want = {p.name: p.read_text() for p in (GOLDEN / "c").iterdir()}
    assert sorted(got) == sorted(want)
    for name in sorted(set(want) - set(C_NOT_COMPARED)):
        assert not number_mismatches(got[name], want[name]), (name, number_mismatches(got[name], want[name])[:3])


def test_the_record_is_complete():
    """Every design has a record, and the C record holds the law and the glue."""
    assert {p.stem for p in DESIGNS} == {p.stem for p in (GOLDEN / "verify").glob("*.json")}
    assert {"pp_output_ism.c", "pp_output_ism_law.c", "pp_output_ism.h"} <= {p.name for p in (GOLDEN / "c").iterdir()}
