"""``campaign.json``: what a campaign directory was run with (study, its hash, the seed).

The study is stored as a path *relative to the campaign directory* (with its name and the
sha256 of its files), so a campaign directory moved together with its study, or copied to
another checkout, still loads; an absolute path (written before this rule) is read as it is.
Every field is checked when the file is read: a file that is not a JSON object of the
expected fields is a :class:`~workbench.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

from ..config import MAX_SEED
from ..errors import ConfigError

__all__ = [
    "MANIFEST",
    "REPORT",
    "Manifest",
    "check_campaign_directory",
    "read_manifest",
    "write_manifest",
]

MANIFEST = "campaign.json"
#: The page of a study report (``compare``): a directory holding one is not a campaign's.
REPORT = "index.html"
_HASH = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class Manifest:
    """The contents of ``campaign.json``.

    Attributes
    ----------
    study : Path
        The study file, resolved against the campaign directory.
    stored : str
        The path as written in the file (relative to the campaign directory).
    study_hash : str
        sha256 over the study file and the files it names.
    seed : int
        The campaign seed.
    """

    study: Path
    stored: str
    study_hash: str
    seed: int


def read_manifest(out_dir: str | PathLike[str]) -> Manifest | None:
    """The manifest of the campaign in ``out_dir``, or None when there is none.

    Raises
    ------
    ConfigError
        The file cannot be read, is not UTF-8 JSON, not an object, or a field is missing or
        of the wrong type (the message names the file and the key).
    """
    out = Path(out_dir)
    man = out / MANIFEST
    if not man.exists():
        return None
    where = str(man)
    try:
        raw = man.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the campaign manifest: {exc.strerror or exc}", file=where) from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"expected the JSON object workbench writes, found bytes that are not UTF-8 text "
                          f"(byte {raw[:64].hex(' ')[:40]}...)", file=where) from None
    try:
        data = json.loads(text)
    except ValueError as exc:
        line = getattr(exc, "lineno", "?")
        msg = getattr(exc, "msg", str(exc))
        raise ConfigError(f"line {line}: expected the JSON object workbench writes, found invalid JSON ({msg})",
                          file=where) from None
    if not isinstance(data, dict):
        raise ConfigError(f"expected a JSON object with study, study_hash and seed, found a {type(data).__name__}",
                          file=where)
    for key in ("study", "study_hash", "seed"):
        if key not in data:
            raise ConfigError("missing; expected the key workbench writes", file=where, key=key)
    study, shash, seed = data["study"], data["study_hash"], data["seed"]
    if not isinstance(study, str) or not study.strip():
        raise ConfigError(f"expected the path of the study file, found {study!r:.40}", file=where, key="study")
    if not isinstance(shash, str) or not _HASH.fullmatch(shash):
        raise ConfigError(f"expected a sha256 of 64 hex digits, found {shash!r:.40}", file=where, key="study_hash")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"expected an integer 0 <= seed <= {MAX_SEED}, found {seed!r:.40}", file=where, key="seed")
    path = Path(study)
    return Manifest(study=path if path.is_absolute() else out / path, stored=study, study_hash=shash, seed=seed)


def write_manifest(out_dir: str | PathLike[str], study_path: str | PathLike[str], study_hash: str, seed: int) -> Path:
    """Write ``campaign.json`` with the study path relative to ``out_dir``."""
    out = Path(out_dir)
    rel = os.path.relpath(Path(study_path).resolve(), out.resolve())
    man = out / MANIFEST
    man.write_text(json.dumps({"study": Path(rel).as_posix(), "study_hash": study_hash, "seed": int(seed)}, indent=2))
    return man


def check_campaign_directory(out_dir: str | PathLike[str], results: str) -> Manifest | None:
    """Refuse, before anything is written, a directory that is not a campaign's: one that
    holds a study report (``index.html``) or a ``results`` file without ``campaign.json``.
    Returns the manifest of a campaign directory (None for a new or empty one)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError("expected a campaign directory, found a file", file=str(out))
    manifest = read_manifest(out)
    if manifest is None:
        if (out / REPORT).exists():
            raise ConfigError(f"holds a study report ({REPORT}) and no {MANIFEST}; expected a campaign directory "
                              "or a new one (a campaign never writes into a study report)", file=str(out))
        if (out / results).exists():
            raise ConfigError(f"holds a {results} without {MANIFEST}: its seed and study are unknown; "
                              "expected a campaign directory written by workbench, or an empty one", file=str(out))
    return manifest
