"""Behaviour unchanged by the restructuring: the recorded outputs of tests/golden.py.

Source: the architecture issue: "Before the move, record the demo study's metrics.csv, the
verify --json of every design and the generated C of one design. A test proves they are the
same afterwards: numbers bit-identical, C byte-identical except its version comment."
The record was made by ``python -m tests.golden`` from the code before the move.
"""

from __future__ import annotations

import json

import pytest

from tests.golden import DESIGNS, GOLDEN, generated_c, metrics_csv, verify_json


@pytest.mark.slow
def test_demo_study_metrics_are_bit_identical(tmp_path):
    from tests.pinned import demo_study

    got = metrics_csv(demo_study(str(tmp_path / "cache")), tmp_path / "report")
    assert got == (GOLDEN / "metrics.csv").read_text()


@pytest.mark.parametrize("path", DESIGNS, ids=[p.stem for p in DESIGNS])
def test_verify_json_is_identical(path):
    assert verify_json(path) == json.loads((GOLDEN / "verify" / f"{path.stem}.json").read_text())


def test_generated_c_is_byte_identical(tmp_path):
    got = generated_c(tmp_path)
    want = {p.name: p.read_text() for p in (GOLDEN / "c").iterdir()}
    assert sorted(got) == sorted(want)
    for name in want:
        assert got[name] == want[name], name


def test_the_record_is_complete():
    """Every design has a record, and the C record holds the law and the glue."""
    assert {p.stem for p in DESIGNS} == {p.stem for p in (GOLDEN / "verify").glob("*.json")}
    assert {"pp_output_ism.c", "pp_output_ism_law.c", "pp_output_ism.h"} <= {p.name for p in (GOLDEN / "c").iterdir()}
