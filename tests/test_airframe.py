"""Tests of workbench.airframe: the airframe YAML format, its schema and its loader.

Sources cited in the docstrings:

* "Table 1" -- Table 1 of Jiang, Lin & Song (2019);
* "Eq. (n)" -- the paper's equations (Sec. 2 model, Eqs. 35-36 command solve, Eq. 38 flapping);
* "NOTES 6" -- docs/paper-notes.md#item-6 (diagonal A, control matrix B);
* "schema" -- the airframe file-format specification (module docstring of workbench/model/airframe.py):
  every failure is a ConfigError naming file, key path, expected and found.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from workbench.model.airframe import ActuatorLimits
from workbench.model import Airframe, airframe_from_dict, load_airframe
from workbench.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
JIANG = ROOT / "models" / "jiang2019.yaml"
COUPLED = ROOT / "tests" / "data" / "coupled.yaml"


@pytest.fixture(scope="module")
def jiang_dict() -> dict[str, Any]:
    """The valid jiang2019 airframe as a plain dict (read with plain PyYAML)."""
    return yaml.safe_load(JIANG.read_text(encoding="utf-8"))


def _write(tmp_path: Path, text: str | bytes, name: str = "bad_airframe.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _dump(tmp_path: Path, data: Any, name: str = "bad_airframe.yaml") -> Path:
    return _write(tmp_path, yaml.safe_dump(data, sort_keys=False), name)


def _mutated(base: dict[str, Any], path: tuple[Any, ...], value: Any = None, *, delete: bool = False):
    data = copy.deepcopy(base)
    target = data
    for part in path[:-1]:
        target = target[part]
    if delete:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return data


def _expect(path: Path, *fragments: str) -> ConfigError:
    """Load ``path``, expect a ConfigError naming the file and every fragment."""
    with pytest.raises(ConfigError) as info:
        load_airframe(path)
    message = str(info.value)
    assert message.startswith(str(path)), message
    assert "\n" not in message, message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    return info.value


# --------------------------------------------------------------------------- valid files


def test_jiang2019_matches_table1():
    """Source: Table 1 (m, g, J, Z_w, Z_col, A, B) with NOTES 6 (diagonal A, B), Eq. (38) tau_f."""
    af = load_airframe(JIANG)
    assert isinstance(af, Airframe)
    assert af.name == "jiang2019"
    assert af.mass == 8.2
    assert af.gravity == 9.8
    assert (af.inertia.Jxx, af.inertia.Jyy, af.inertia.Jzz, af.inertia.Jxz) == (0.18, 0.34, 0.28, 0.0)
    np.testing.assert_array_equal(af.inertia_matrix, np.diag([0.18, 0.34, 0.28]))
    assert af.thrust.Z_w == -0.7615
    assert af.thrust.Z_col == -131.4125
    np.testing.assert_array_equal(af.omega_coefficient, np.diag([-48.1757, -25.5048, -0.9808]))
    np.testing.assert_array_equal(
        af.control_matrix,
        [[0, 0, 1689.5, 0], [0, 894.5, 0, 0], [-0.3705, 0, 0, 135.8]],
    )
    assert af.flapping.tau_f == 0.1
    assert af.source == str(JIANG)


def test_jiang2019_has_no_actuator_limits():
    """Source: the paper gives no actuator limits, so jiang2019.yaml leaves them out (schema)."""
    af = load_airframe(str(JIANG))
    assert af.actuator_limits is None
    assert af.actuator_lower is None and af.actuator_upper is None
    assert "actuator_limits" not in af.to_dict()


def test_matrix_views_are_fresh_float64_arrays():
    """Source: schema (numpy views: fresh float64 arrays each call, shapes of Eqs. 5 and 9)."""
    af = load_airframe(JIANG)
    for attr, shape in [("inertia_matrix", (3, 3)), ("omega_coefficient", (3, 3)), ("control_matrix", (3, 4))]:
        first = getattr(af, attr)
        assert first.dtype == np.float64 and first.shape == shape
        first[...] = 123.0
        assert not np.any(getattr(af, attr) == 123.0)
    assert isinstance(af.rotor.control_matrix, tuple)
    assert all(isinstance(row, tuple) for row in af.rotor.control_matrix)
    assert not np.signbit(af.inertia_matrix).any()  # J_xz = 0 gives +0.0, not -0.0


def test_airframe_is_frozen_and_hashable():
    """Source: schema (frozen pydantic models, matrices stored as tuples: hashable)."""
    af = load_airframe(JIANG)
    with pytest.raises(ValidationError):
        af.mass = 9.0
    with pytest.raises(ValidationError):
        af.inertia.Jxx = 1.0
    with pytest.raises(TypeError):
        af.rotor.control_matrix[0][0] = 1.0  # type: ignore[index]
    assert hash(af) == hash(load_airframe(JIANG))
    assert len({af, load_airframe(JIANG), load_airframe(COUPLED)}) == 2


def test_round_trip_to_dict(jiang_dict):
    """Source: schema (to_dict -> airframe_from_dict is the identity; equality ignores source)."""
    for path in (JIANG, COUPLED):
        af = load_airframe(path)
        plain = af.to_dict()
        again = airframe_from_dict(plain, source="copy")
        assert again == af
        assert again.source == "copy" and af.source == str(path)
        # plain data only: survives a YAML dump and reload
        assert airframe_from_dict(yaml.safe_load(yaml.safe_dump(plain))) == af
    assert airframe_from_dict(jiang_dict) == load_airframe(JIANG)
    assert airframe_from_dict(jiang_dict).source == "<dict>"


def test_content_hash_stable_and_sensitive(jiang_dict):
    """Source: schema (content_hash: sha256 of a canonical JSON of to_dict, for caches)."""
    af = load_airframe(JIANG)
    h = af.content_hash()
    assert len(h) == 64 and int(h, 16) >= 0
    assert h == load_airframe(JIANG).content_hash() == airframe_from_dict(af.to_dict()).content_hash()
    # reordered keys and ints written for floats give the same canonical content
    reordered = {k: jiang_dict[k] for k in reversed(list(jiang_dict))}
    reordered = _mutated(reordered, ("inertia", "Jxz"), 0)
    assert airframe_from_dict(reordered).content_hash() == h
    changed = airframe_from_dict(_mutated(jiang_dict, ("rotor", "control_matrix", 2, 0), -0.3706))
    assert changed.content_hash() != h
    assert changed != af
    assert airframe_from_dict(_mutated(jiang_dict, ("mass",), 8.21)).content_hash() != h


def test_coupled_airframe_inertia_eq5():
    """Source: Eq. (5), J = [[Jxx, 0, -Jxz], [0, Jyy, 0], [-Jxz, 0, Jzz]]; tests/data/coupled.yaml."""
    af = load_airframe(COUPLED)
    jxz = af.inertia.Jxz
    assert jxz == 0.03
    J = af.inertia_matrix
    np.testing.assert_array_equal(
        J, [[af.inertia.Jxx, 0, -jxz], [0, af.inertia.Jyy, 0], [-jxz, 0, af.inertia.Jzz]]
    )
    assert J[0, 2] == J[2, 0] == -0.03
    assert J[0, 1] == J[1, 0] == J[1, 2] == J[2, 1] == 0.0
    assert np.all(np.linalg.eigvalsh(J) > 0)


def test_coupled_airframe_matrices_and_limits():
    """Source: tests/data/coupled.yaml spec (coupled A, every B entry non-zero, B(2) of Eq. 36
    well conditioned, actuator limits present)."""
    af = load_airframe(COUPLED)
    A, B = af.omega_coefficient, af.control_matrix
    assert np.count_nonzero(A - np.diag(np.diag(A))) > 0
    assert np.all(B != 0)
    assert np.linalg.cond(B[:, 1:]) < 100
    assert isinstance(af.actuator_limits, ActuatorLimits)
    assert af.actuator_limits.col == (-0.25, 0.35)
    np.testing.assert_array_equal(af.actuator_lower, [-0.25, -0.30, -0.30, -0.45])
    np.testing.assert_array_equal(af.actuator_upper, [0.35, 0.30, 0.30, 0.45])
    assert af.actuator_lower.dtype == np.float64
    assert np.all(af.actuator_lower < af.actuator_upper)


# --------------------------------------------------------------------------- file level


def test_missing_file(tmp_path):
    """Source: schema (file does not exist)."""
    _expect(tmp_path / "nope.yaml", "nope.yaml", "not found", "expected an existing")


def test_directory(tmp_path):
    """Source: schema (file is a directory)."""
    _expect(tmp_path, "expected an airframe YAML file", "found a directory")


def test_not_utf8(tmp_path):
    """Source: schema (file not UTF-8)."""
    path = _write(tmp_path, b"name: caf\xe9\n", "latin1.yaml")
    err = _expect(path, "latin1.yaml", "expected UTF-8", "found byte 0xe9", "offset 9")
    assert isinstance(err.__cause__, UnicodeDecodeError)


def test_malformed_yaml_gives_line_and_column(tmp_path):
    """Source: schema (malformed YAML: line and column from yaml's problem_mark)."""
    path = _write(tmp_path, "name: x\nmass: 8.2\ninertia:\n  Jxx: [0.18\n", "broken.yaml")
    err = _expect(path, "broken.yaml", "malformed YAML", "line 5, column 1", "expected ',' or ']'")
    assert isinstance(err.__cause__, yaml.YAMLError)
    path = _write(tmp_path, "name: x\n  mass: 1\n", "indent.yaml")
    _expect(path, "malformed YAML at line 2, column 7", "mapping values are not allowed")


def test_yaml_forbidden_character(tmp_path):
    """Source: schema (malformed YAML: position of a character YAML does not allow)."""
    path = _write(tmp_path, "name: x\nmass: \x01\n")
    _expect(path, "malformed YAML at line 2, column 7", "found character #x0001")


def test_duplicate_key(tmp_path):
    """Source: schema (a typo must fail): a key given twice is rejected, not silently overridden."""
    path = _write(tmp_path, JIANG.read_text(encoding="utf-8") + "mass: 9.0\n")
    _expect(path, "duplicate key 'mass'", "first defined at line")


@pytest.mark.parametrize(
    "text, found",
    [("- 1\n- 2\n", "found list [1, 2]"), ("42\n", "found int 42"), ("", "found an empty document"),
     ("just text\n", "found str 'just text'")],
)
def test_top_level_not_a_mapping(tmp_path, text, found):
    """Source: schema (top level not a mapping)."""
    _expect(_write(tmp_path, text), "top level", "expected a mapping with keys name,", found)


# --------------------------------------------------------------------------- keys and types


def test_missing_key(tmp_path, jiang_dict):
    """Source: schema (missing keys), Table 1 (mass in kg), Eq. (38) (tau_f)."""
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("mass",), delete=True)),
            ": mass: missing required key", "expected 'mass'", "kg", "found nothing")
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("flapping", "tau_f"), delete=True)),
            "flapping.tau_f: missing required key", "Eq. 38")
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("rotor",), delete=True)), ": rotor: missing")


def test_unknown_key_lists_allowed(tmp_path, jiang_dict):
    """Source: schema (extra="forbid": a typo fails and the allowed keys are listed)."""
    data = _mutated(jiang_dict, ("masss",), 8.2)
    _expect(_dump(tmp_path, data), ": masss: unknown key 'masss'",
            "allowed keys: name, description, mass, gravity, inertia")
    data = _mutated(jiang_dict, ("inertia", "Jxy"), 0.0)
    _expect(_dump(tmp_path, data), "inertia.Jxy: unknown key", "Jxx, Jyy, Jzz, Jxz")
    limits = {"col": [-1, 1], "lon": [-1, 1], "lat": [-1, 1], "ped": [-1, 1], "yaw": [-1, 1]}
    data = _mutated(jiang_dict, ("actuator_limits",), limits)
    _expect(_dump(tmp_path, data), "actuator_limits.yaw: unknown key", "col, lon, lat, ped")


def test_non_string_key(tmp_path):
    """Source: schema (keys are names): a YAML integer key is rejected with its path."""
    text = JIANG.read_text(encoding="utf-8").replace("  Jxz: 0.0", "  Jxz: 0.0\n  7: 1.0")
    _expect(_write(tmp_path, text), "inertia: expected string keys", "found key int 7")


def test_string_where_number_expected(tmp_path, jiang_dict):
    """Source: schema (wrong types: a string where a number is expected), list indices in key path."""
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("mass",), "8.2 kg")),
            ": mass: expected a finite real number", "found str '8.2 kg'")
    data = _mutated(jiang_dict, ("rotor", "control_matrix", 1, 2), "zero")
    _expect(_dump(tmp_path, data), "rotor.control_matrix[1][2]: expected a finite real number",
            "found str 'zero'")


def test_boolean_is_not_a_number(tmp_path):
    """Source: schema (reject booleans as numbers; YAML 1.1 reads `yes` as true)."""
    text = JIANG.read_text(encoding="utf-8").replace("  Jxz: 0.0", "  Jxz: yes")
    _expect(_write(tmp_path, text), "inertia.Jxz: expected a finite real number", "found bool True")


def test_wrong_type_for_section(tmp_path, jiang_dict):
    """Source: schema (wrong types: a list where a mapping is expected)."""
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("inertia",), [0.18, 0.34, 0.28])),
            ": inertia: expected a mapping with keys Jxx, Jyy, Jzz, Jxz", "found list [0.18")


@pytest.mark.parametrize(
    "value, found",
    [("jiang-2019", "found str 'jiang-2019'"), ("2019jiang", "found str '2019jiang'"),
     (2019, "found int 2019"), ("", "found str ''")],
)
def test_name_must_be_identifier(tmp_path, jiang_dict, value, found):
    """Source: schema (name is a C symbol prefix: [A-Za-z_][A-Za-z0-9_]*)."""
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("name",), value)),
            ": name: expected an identifier matching [A-Za-z_][A-Za-z0-9_]*", found)


def test_description_must_be_text(tmp_path, jiang_dict):
    """Source: schema (description: optional free text)."""
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("description",), 3)),
            ": description: expected free text", "found int 3")
    assert airframe_from_dict(_mutated(jiang_dict, ("description",), delete=True)).description is None


# --------------------------------------------------------------------------- shapes and numbers


@pytest.mark.parametrize(
    "key, value, fragments",
    [
        ("control_matrix", [[0, 0, 1689.5, 0], [0, 894.5, 0], [-0.3705, 0, 0, 135.8]],
         ["rotor.control_matrix: expected 3x4 matrix", "found 3 rows of lengths [4, 3, 4]"]),
        ("control_matrix", [[0, 0, 1689.5, 0], [0, 894.5, 0, 0]],
         ["rotor.control_matrix: expected 3x4 matrix", "found 2 rows of lengths [4, 4]"]),
        ("control_matrix", 5.0, ["rotor.control_matrix: expected 3x4 matrix", "found float 5.0"]),
        ("omega_coefficient", [-48.1757, -25.5048, -0.9808],
         ["rotor.omega_coefficient: expected 3x3 matrix", "found 3 rows of types"]),
        ("omega_coefficient", [[1, 0, 0, 0], [0, 1, 0], [0, 0, 1]],
         ["rotor.omega_coefficient: expected 3x3 matrix", "found 3 rows of lengths [4, 3, 3]"]),
    ],
)
def test_matrix_shape(tmp_path, jiang_dict, key, value, fragments):
    """Source: Eq. (9) (A is 3x3, B is 3x4); schema (wrong matrix shapes)."""
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("rotor", key), value)), *fragments)


@pytest.mark.parametrize(
    "yaml_value, found", [(".nan", "found NaN"), (".inf", "found infinity"), ("-.inf", "found -infinity")]
)
@pytest.mark.parametrize(
    "old, key",
    [("mass: 8.2", "mass"), ("  Z_w: -0.7615", "thrust.Z_w"),
     ("    - [0.0, 894.5, 0.0, 0.0]", "rotor.control_matrix[1][1]")],
)
def test_nan_and_infinity(tmp_path, yaml_value, found, old, key):
    """Source: schema (NaN or infinite numbers, YAML .nan / .inf)."""
    text = JIANG.read_text(encoding="utf-8")
    assert old in text
    new = old.replace("894.5", yaml_value) if "894.5" in old else old.split(":")[0] + ": " + yaml_value
    path = _write(tmp_path, text.replace(old, new, 1))
    _expect(path, f": {key}: expected a finite real number", found)


@pytest.mark.parametrize("key", [("mass",), ("gravity",), ("flapping", "tau_f")])
@pytest.mark.parametrize("value", [0, -8.2])
def test_non_positive_mass_gravity_tau_f(tmp_path, jiang_dict, key, value):
    """Source: Eqs. (2) and (38) need m > 0, g > 0, tau_f > 0; schema (non-positive)."""
    _expect(_dump(tmp_path, _mutated(jiang_dict, key, value)),
            f": {'.'.join(key)}: expected a positive number (> 0)", f"found {float(value)!r}")


def test_inertia_not_positive_definite(tmp_path, jiang_dict):
    """Source: Eq. (5) with Jxx = Jzz = 0.2, Jxz = 0.3 has eigenvalues -0.1, 0.34, 0.5."""
    data = _mutated(jiang_dict, ("inertia",), {"Jxx": 0.2, "Jyy": 0.34, "Jzz": 0.2, "Jxz": 0.3})
    _expect(_dump(tmp_path, data), ": inertia: expected a symmetric positive definite",
            "found eigenvalues [-0.1, 0.34, 0.5]")
    data = _mutated(jiang_dict, ("inertia", "Jyy"), -0.34)
    _expect(_dump(tmp_path, data), ": inertia: expected a symmetric positive definite", "-0.34")


def test_control_block_b2_singular(tmp_path, jiang_dict):
    """Source: Eq. (36) solves with B(2) = columns 2-4 of B; N_ped = 0 makes it singular."""
    data = _mutated(jiang_dict, ("rotor", "control_matrix", 2, 3), 0.0)
    _expect(_dump(tmp_path, data), ": rotor.control_matrix: expected columns 2-4",
            "B(2)", "Eq. (36)", "condition number <= 1e+08", "found singular", "condition number inf")


def test_control_block_b2_numerically_singular(tmp_path, jiang_dict):
    """Source: Eq. (36); schema (condition number above 1e8 is an error giving it).
    With N_ped = 1e-6 the singular values are 1689.5, 894.5, 1e-6: condition 1.69e9."""
    data = _mutated(jiang_dict, ("rotor", "control_matrix", 2, 3), 1e-6)
    _expect(_dump(tmp_path, data), ": rotor.control_matrix:", "found numerically singular",
            "condition number 1.690e+09")
    # column 1 (collective) does not enter B(2): zeroing it is fine (as in Table 1 rows 1-2)
    ok = _mutated(jiang_dict, ("rotor", "control_matrix", 2, 0), 0.0)
    assert airframe_from_dict(ok).control_matrix[2, 0] == 0.0


def test_zero_z_col(tmp_path, jiang_dict):
    """Source: Eq. (35) divides by Z_col; T_m = m (g - Z_w w - Z_col delta_col) (after Eq. 11)."""
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("thrust", "Z_col"), 0)),
            ": thrust.Z_col: expected a non-zero number", "Eq. 35", "found 0")


@pytest.mark.parametrize("bad", [[0.3, -0.3], [0.2, 0.2]])
def test_actuator_limits_lower_not_below_upper(tmp_path, jiang_dict, bad):
    """Source: schema (actuator limits with lower >= upper)."""
    limits = {"col": [-0.3, 0.3], "lon": [-0.3, 0.3], "lat": bad, "ped": [-0.5, 0.5]}
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("actuator_limits",), limits)),
            ": actuator_limits.lat: expected lower < upper",
            f"found lower = {bad[0]!r} >= upper = {bad[1]!r}")


def test_actuator_limits_shape(tmp_path, jiang_dict):
    """Source: schema (each actuator limit is a pair [lower, upper] in rad)."""
    limits = {"col": [-0.3, 0.0, 0.3], "lon": [-0.3, 0.3], "lat": [-0.3, 0.3], "ped": [-0.5, 0.5]}
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("actuator_limits",), limits)),
            ": actuator_limits.col: expected a pair [lower, upper]", "found list [-0.3, 0.0, 0.3]")
    limits = {"col": [-0.3, "x"], "lon": [-0.3, 0.3], "lat": [-0.3, 0.3], "ped": [-0.5, 0.5]}
    _expect(_dump(tmp_path, _mutated(jiang_dict, ("actuator_limits",), limits)),
            ": actuator_limits.col[1]: expected a finite real number", "found str 'x'")


def test_several_errors_are_joined_on_one_line(tmp_path, jiang_dict):
    """Source: schema (the first error leads; others may be joined; no raw pydantic text)."""
    data = _mutated(_mutated(jiang_dict, ("mass",), "heavy"), ("gravity",), delete=True)
    err = _expect(_dump(tmp_path, data), ": mass: expected a finite real number", "1 more error",
                  "gravity: missing required key")
    assert err.key == "mass"
    assert isinstance(err.__cause__, ValidationError)
    assert "errors.pydantic.dev" not in str(err) and "validation error" not in str(err)


def test_from_dict_names_source(jiang_dict):
    """Source: schema (airframe_from_dict errors name `source`)."""
    with pytest.raises(ConfigError, match=r"^my_source: mass: expected a positive"):
        airframe_from_dict(_mutated(jiang_dict, ("mass",), -1.0), source="my_source")
    with pytest.raises(ConfigError, match=r"^<dict>: top level: expected a mapping"):
        airframe_from_dict([1, 2])  # type: ignore[arg-type]


# --------------------------------------------------------------------------- property tests

_scalars = (
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
)
_junk = st.recursive(
    _scalars,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=5),
    max_leaves=20,
)
_FUZZ = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _paths(data: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out: list[tuple[Any, ...]] = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else []
    for key, value in items:
        out.append(prefix + (key,))
        out.extend(_paths(value, prefix + (key,)))
    return out


def _load_text_or_config_error(path: Path) -> None:
    try:
        af = load_airframe(path)
    except ConfigError as err:
        assert str(err).startswith(str(path))
    else:
        assert isinstance(af, Airframe)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@_FUZZ
@given(document=_junk | st.dictionaries(st.sampled_from(list(Airframe.model_fields)), _junk))
def test_fuzz_random_documents(fuzz_dir, document):
    """Source: schema (the loader raises nothing but ConfigError): random nested YAML documents."""
    path = fuzz_dir / "random_document.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    _load_text_or_config_error(path)
    try:
        airframe_from_dict(document)
    except ConfigError:
        pass


@_FUZZ
@given(data=st.data())
def test_fuzz_mutations_of_jiang2019(fuzz_dir, jiang_dict, data):
    """Source: schema: deleting keys, replacing values with junk, adding keys to jiang2019."""
    doc = copy.deepcopy(jiang_dict)
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        paths = _paths(doc)
        if not paths:
            break
        path = data.draw(st.sampled_from(paths), label="path")
        parent = doc
        for part in path[:-1]:
            parent = parent[part]
        action = data.draw(st.sampled_from(["delete", "replace", "add"]), label="action")
        if action == "delete":
            del parent[path[-1]]
        elif action == "replace":
            parent[path[-1]] = data.draw(_junk, label="junk")
        elif isinstance(parent, dict):
            parent[data.draw(st.text(max_size=8), label="new key")] = data.draw(_junk, label="junk")
        else:
            parent.insert(path[-1], data.draw(_junk, label="junk"))
    try:
        af = airframe_from_dict(doc, source="mutant")
    except ConfigError as err:
        assert str(err).startswith("mutant: ")
    else:
        assert af == airframe_from_dict(af.to_dict())
    path = fuzz_dir / "mutant.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    _load_text_or_config_error(path)


_yamlish = st.text(alphabet=st.sampled_from(list(":-[]{},#&*!|>'\"%@`?\n\t .0123456789abcexyz\\") + ["\x01", "é"]))


@_FUZZ
@given(
    text=st.text(max_size=80) | _yamlish,
    splice=st.booleans(),
    where=st.floats(0, 1),
    raw=st.one_of(st.none(), st.binary(max_size=40)),
)
def test_fuzz_random_text(fuzz_dir, text, splice, where, raw):
    """Source: schema: random strings (alone or spliced into jiang2019.yaml) and bytes as files."""
    if splice:
        base = JIANG.read_text(encoding="utf-8")
        cut = int(where * len(base))
        text = base[:cut] + text + base[cut:]
    path = fuzz_dir / "random_text.yaml"
    if raw is not None:
        path.write_bytes(text.encode("utf-8") + raw)
    else:
        path.write_text(text, encoding="utf-8")
    _load_text_or_config_error(path)

