"""`workbench identify` on the command line, and the user's whole loop: excite -> fly (compare) -> identify -> design -> verify -> codegen.

Sources: the issue's "a usable result" (the identified airframe is a file the rest of the
workbench loads) and the CLI contract of docs/design.md (one line and a non-zero exit for
bad input, existing outputs left as they were). The numbers: the log is a closed-loop flight
of the paper's airframe with no wind and no model error, so the identification from a file
20 % off recovers Table 1 (to 1e-6 relative, as tests/test_identify_sil.py measures).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbench.cli import main
from workbench.model.airframe import load_airframe
from workbench.model.helicopter import airframe_parameters

from test_identify import wrong_airframe

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "jiang2019.yaml"
DESIGN = ROOT / "designs" / "jiang2019" / "pp_output_ism.yaml"


def _initial(tmp_path) -> Path:
    """The paper's airframe with its 24 default free parameters 20 % off, as a file."""
    from workbench.identification.output import airframe_text  # noqa: F401  (the writer is tested elsewhere)
    data = wrong_airframe(load_airframe(PAPER)).to_dict()
    data["name"] = "initial_guess"
    path = tmp_path / "initial.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """`workbench excite` then `workbench compare` of a hover study flying it: the series CSV."""
    tmp = tmp_path_factory.mktemp("flight")
    assert main(["excite", "--airframe", str(PAPER), "-o", str(tmp / "exc"), "--kind", "3211",
                 "--amplitude", "col=0.02,lon=0.04,lat=0.04,ped=0.01", "--sample-time", "0.001"]) == 0
    seq = np.loadtxt(tmp / "exc" / "excitation.csv", delimiter=",", skiprows=1)
    study = {
        "name": "identification_flight", "description": "hover, no wind, no model error, the 3-2-1-1s",
        "airframe": str(PAPER), "designs": [str(DESIGN)],
        "scenario": {"duration": float(np.ceil(seq[-1, 0])) + 2.0, "sample_time": 0.001, "flapping": True,
                     "reference": {"type": "hover", "position": [0.0, 0.0, 0.0], "psi": 0.0},
                     "disturbances": {"uncertainty": "none"}, "wind": {"mean": [0.0, 0.0], "sigma": 0.0},
                     "excitation": {"file": "exc/excitation.csv", "start": 1.0}},
    }
    (tmp / "study.yaml").write_text(yaml.safe_dump(study, sort_keys=False))
    # every sample of the flight: a decimated series holds sampled, not held, commands
    assert main(["compare", str(tmp / "study.yaml"), "-o", str(tmp / "report"), "--series-every", "1"]) == 0
    csv = tmp / "report" / "series" / "pp_output_ism.csv"
    assert csv.is_file()
    return tmp, csv


@pytest.mark.slow
def test_excite_fly_identify_design_verify_codegen(flight, tmp_path, capsys):
    """The README's path: the identified file recovers Table 1 and a design on it verifies and
    generates C (verify exits 0 or 1, a judgement; never 2, which would be a file it cannot use)."""
    _tmp, csv = flight
    out = tmp_path / "identified.yaml"
    assert main(["identify", str(csv), "--airframe", str(_initial(tmp_path)), "-o", str(out), "--quiet",
                 "--validation", "0.2", "--window", "1.0"]) == 0
    printed = capsys.readouterr().out
    assert "airframe" in printed and str(out) in printed
    af = load_airframe(out)
    truth, got = airframe_parameters(load_airframe(PAPER)), airframe_parameters(af)
    scale = np.maximum(np.abs(truth), 1.0)
    assert np.max(np.abs(got - truth) / scale) < 1e-6
    assert (tmp_path / "identified.identify.json").is_file()
    assert (tmp_path / "identified_report" / "index.html").is_file()
    design = yaml.safe_load(DESIGN.read_text())
    design["airframe"] = str(out)
    (tmp_path / "design.yaml").write_text(yaml.safe_dump(design, sort_keys=False))
    assert main(["verify", str(tmp_path / "design.yaml")]) in (0, 1)
    assert main(["codegen", str(tmp_path / "design.yaml"), "-o", str(tmp_path / "c")]) == 0


def test_bad_input_is_one_line_and_leaves_outputs(tmp_path, capsys):
    """A log that is not there, a free key the model lacks, an output that is not a .yaml:
    exit 2, one line naming the file or option, and an existing output file untouched."""
    out = tmp_path / "identified.yaml"
    out.write_text("keep me\n")
    shutil.copy(PAPER, tmp_path / "a.yaml")
    cases = [
        (["identify", str(tmp_path / "missing.csv"), "--airframe", str(PAPER), "-o", str(out)], "missing.csv"),
        (["identify", str(tmp_path / "a.yaml"), "--airframe", str(PAPER), "-o", str(out)], "a.yaml"),
        (["identify", str(tmp_path / "a.yaml"), "--airframe", str(PAPER), "-o", str(tmp_path / "x.txt")], "-o"),
    ]
    for argv, named in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and named in err[0], err
        assert "Traceback" not in err[0]
    assert out.read_text() == "keep me\n"


def test_a_free_key_the_model_lacks_is_named(flight, tmp_path, capsys):
    """--free rotor.damping: exit 2, the option named, nothing written."""
    _tmp, csv = flight
    out = tmp_path / "identified.yaml"
    assert main(["identify", str(csv), "--airframe", str(PAPER), "-o", str(out), "--free", "rotor.damping"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--free" in err[0] and "rotor.damping" in err[0]
    assert not out.exists()
