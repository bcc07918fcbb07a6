"""The project's own docs stay complete and every citation of them resolves.

Sources: the file schemas themselves (pydantic models of the airframe, design and study
files: every key a user can write must be documented in docs/files.md), and the rule that
the repository stands alone: a citation ``docs/<file>.md#<anchor>`` anywhere in a tracked
file, or a link ``(<file>.md#<anchor>)`` / ``(#<anchor>)`` inside docs/, must name an
existing docs file and an anchor defined in it (``<a id="...">`` or a heading).
"""

from __future__ import annotations

import re
import subprocess
import typing
from pathlib import Path

import pytest
import yaml
from pydantic import BaseModel

# The schemas of the three file formats. Keep these imports together: the modules will move.
from workbench.model import Airframe
from workbench.design import DesignSpec
from workbench.study import StudySpec

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FILES_MD = DOCS / "files.md"

#: file format -> (root schema, the level-2 heading of its section in docs/files.md)
FORMATS = {
    "airframe": (Airframe, "Airframe file"),
    "design": (DesignSpec, "Design file"),
    "study": (StudySpec, "Study file"),
}


# --------------------------------------------------------------------------- schema walk
def _members(annotation) -> list[type[BaseModel]]:
    """The pydantic models inside an annotation (through Optional, Union, Annotated, list)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        out += [m for m in _members(arg) if m not in out]
    return out


def _discriminator(model: type[BaseModel], members: list[type[BaseModel]]) -> str:
    """The field whose single Literal value tells the union's members apart."""
    common = set.intersection(*(set(m.model_fields) for m in members))
    for name in sorted(common):
        values = [typing.get_args(m.model_fields[name].annotation) for m in members]
        if all(len(v) == 1 for v in values) and len({v[0] for v in values}) == len(members):
            return name
    raise AssertionError(f"{model.__name__}: a union of models without a discriminator: {members}")


def schema_keys(model: type[BaseModel], prefix: str = "", tags: tuple[str, ...] = ()):
    """Yield (dotted key path, tags) for every key of a file schema, recursively.

    ``tags`` are the choices (``"method: lqr"``, ``"type: second_order"``) that select the
    union members on the way to the key; keys of a member are documented under a heading
    naming its choice.
    """
    for name, field in model.model_fields.items():
        path = f"{prefix}{name}"
        yield path, tags
        members = _members(field.annotation)
        if len(members) > 1:
            disc = _discriminator(model, members)
            for m in members:
                tag = f"{disc}: {typing.get_args(m.model_fields[disc].annotation)[0]}"
                yield from schema_keys(m, f"{path}.", tags + (tag,))
        elif members:
            yield from schema_keys(members[0], f"{path}.", tags)


# --------------------------------------------------------------------------- docs parsing
def documented_rows(text: str) -> list[tuple[str, str, set[str]]]:
    """(level-2 section, headings below it, keys in the row's first cell) per table row."""
    rows = []
    section, sub = "", {}
    for line in text.splitlines():
        m = re.match(r"^(#{2,6})\s+(.*)$", line)
        if m:
            level = len(m.group(1))
            if level == 2:
                section, sub = m.group(2).strip(), {}
            else:
                sub = {k: v for k, v in sub.items() if k < level}
                sub[level] = m.group(2).strip()
            continue
        if line.startswith("|"):
            cells = line.strip().strip("|").split("|")
            keys = set(re.findall(r"`([^`]+)`", cells[0]))
            rows.append((section, " ".join(sub[k] for k in sorted(sub)), keys))
    return rows


def missing_keys(text: str) -> list[str]:
    """Keys of the three schemas with no table row in the right section of ``text``."""
    rows = documented_rows(text)
    missing = []
    for fmt, (model, heading) in FORMATS.items():
        for path, tags in schema_keys(model):
            ok = any(
                section == heading and path in keys and all(f"`{t}`" in where for t in tags)
                for section, where, keys in rows
            )
            if not ok:
                missing.append(f"{fmt}: {path}" + (f" (under a heading with {', '.join(tags)})" if tags else ""))
    return missing


def test_schema_walk_reaches_nested_models_and_union_members():
    """The walk itself: nested models (inertia.Jxx), optional models (actuator_limits.col),
    discriminated unions with their tags (nominal: method; law, reference: type), a plain
    union with a model (ism.manifold.matrix) and the Monte Carlo section."""
    keys = {fmt: dict(schema_keys(model)) for fmt, (model, _) in FORMATS.items()}
    assert keys["airframe"]["inertia.Jxx"] == () and "actuator_limits.col" in keys["airframe"]
    assert keys["design"]["position.nominal.poles"] == ("method: pole_placement",)
    assert keys["design"]["yaw.ism.law.epsilon"] == ("type: boundary_layer",)
    assert "position.ism.manifold.matrix" in keys["design"] and "observer.k_f" in keys["design"]
    assert keys["study"]["scenario.reference.position_after"] == ("type: step",)
    assert "montecarlo.perturbations.tau_f" in keys["study"]
    tagged_q = {t for p, t in schema_keys(DesignSpec) if p == "position.nominal.Q"}
    assert tagged_q == {("method: lqr",), ("method: hinf",)}


def test_every_file_key_is_documented():
    """Every key of the airframe, design and study schemas has a row in docs/files.md."""
    assert missing_keys(FILES_MD.read_text(encoding="utf-8")) == []


def test_missing_key_is_detected():
    """The check fails when one row is gone, or a key sits under the wrong choice."""
    text = FILES_MD.read_text(encoding="utf-8")
    row = next(line for line in text.splitlines() if line.startswith("| `montecarlo.perturbations.tau_f`"))
    assert missing_keys(text.replace(row + "\n", "")) == ["study: montecarlo.perturbations.tau_f"]
    moved = text.replace("### Nominal synthesis `method: gain`", "### Nominal synthesis, explicit")
    assert "design: position.nominal.K (under a heading with method: gain)" in missing_keys(moved)


def test_examples_in_files_md_are_valid():
    """The first example of each section is a complete, valid file of its format."""
    from workbench.config import validate

    text = FILES_MD.read_text(encoding="utf-8")
    sections = re.split(r"^## ", text, flags=re.M)
    for _, (model, heading) in FORMATS.items():
        body = next(s for s in sections if s.startswith(heading))
        example = re.search(r"```yaml\n(.*?)```", body, flags=re.S).group(1)
        validate(model, yaml.safe_load(example), f"docs/files.md ({heading})")


# --------------------------------------------------------------------------- anchors
CITATION = re.compile(r"docs/([A-Za-z0-9_.-]+\.md)#([A-Za-z0-9_-]+)")
LOCAL_LINK = re.compile(r"\]\(([A-Za-z0-9_.-]+\.md)?#([A-Za-z0-9_-]+)\)")


def _tracked_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
        return [ROOT / p for p in out.decode().split("\0") if p]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: every file
        skip = {".git", ".venv", ".workbench_cache", ".pytest_cache", "__pycache__"}
        return [p for p in ROOT.rglob("*") if p.is_file() and not skip & set(p.relative_to(ROOT).parts)]


def anchors_of(text: str) -> set[str]:
    """Anchors a Markdown file defines: explicit ids and GitHub-style heading slugs."""
    ids = set(re.findall(r"<a\s+id=\"([^\"]+)\"", text))
    for heading in re.findall(r"^#{1,6}\s+(.*)$", text, flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        ids.add(slug)
    return ids


def unresolved_citations(files: list[Path], root: Path = ROOT, docs: Path = DOCS) -> list[str]:
    """``<file>: <citation>`` for every citation whose docs file or anchor does not exist."""
    cache: dict[Path, set[str] | None] = {}

    def has(doc: Path, anchor: str) -> bool:
        if doc not in cache:
            cache[doc] = anchors_of(doc.read_text(encoding="utf-8")) if doc.is_file() else None
        return cache[doc] is not None and anchor in cache[doc]

    bad = []
    for path in files:
        if not path.is_file() or path.stat().st_size > 2_000_000:
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        rel = path.relative_to(root)
        for name, anchor in CITATION.findall(text):
            if not has(docs / name, anchor):
                bad.append(f"{rel}: docs/{name}#{anchor}")
        if rel.parts[0] == "docs" and path.suffix == ".md":
            for name, anchor in LOCAL_LINK.findall(text):
                if not has(path.parent / name if name else path, anchor):
                    bad.append(f"{rel}: {name}#{anchor}")
    return bad


def test_every_docs_citation_resolves():
    """Every docs/<file>.md#<anchor> cited in a tracked file exists (and links inside docs/)."""
    assert unresolved_citations(_tracked_files()) == []


def test_paper_notes_anchors():
    """The numbering of the paper notes is kept: items 1-7 and Table 2 have their anchors."""
    anchors = anchors_of((DOCS / "paper-notes.md").read_text(encoding="utf-8"))
    assert {f"item-{i}" for i in range(1, 8)} | {"table-2"} <= anchors


def test_bad_citation_is_detected(tmp_path):
    """A citation of a missing anchor, or of a missing docs file, is reported."""
    f = tmp_path / "cites.py"
    d = "docs/"  # split, so that this file itself cites nothing
    f.write_text(f"# see {d}paper-notes.md#item-6 and {d}paper-notes.md#item-99, {d}nope.md#x\n")
    bad = unresolved_citations([f], root=tmp_path)
    assert bad == [f"cites.py: {d}paper-notes.md#item-99", f"cites.py: {d}nope.md#x"]
