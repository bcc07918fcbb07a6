"""A minimal PX4 ULog writer, for tests only (the readers' test logs are built, not downloaded).

The binary format of https://docs.px4.io/main/en/dev_log/ulog_file_format.html, version 1,
little endian:

* a 16-byte header: the magic ``ULog\\x01\\x12\\x35``, the version byte (1), the uint64 start
  timestamp (us);
* then messages, each with a 3-byte header (uint16 size of the payload, uint8 type):
  'B' flag bits (8 compat + 8 incompat flag bytes, 3 uint64 appended-data offsets; first,
  recommended for version 1), 'I' information (uint8 key length, key ``"type name"``, value),
  'F' formats (``"name:type field;type field;..."``, the first field ``uint64_t timestamp``),
  'A' add-logged-message (uint8 multi_id, uint16 msg_id, the topic name), then 'D' data
  (uint16 msg_id, the fields packed in the format's order), in time order (a topic's messages
  stay in the order given, so a test can log timestamps that go back).

pyulog reads what this writes (tests/test_identify_logs.py checks the round trip exactly).
"""

from __future__ import annotations

import re
import struct
from os import PathLike

import numpy as np

__all__ = ["MAGIC", "write_ulog"]

MAGIC = b"ULog\x01\x12\x35"
#: ULog type name -> (struct code, numpy dtype).
TYPES = {
    "int8_t": ("b", np.int8), "uint8_t": ("B", np.uint8), "int16_t": ("h", np.int16),
    "uint16_t": ("H", np.uint16), "int32_t": ("i", np.int32), "uint32_t": ("I", np.uint32),
    "int64_t": ("q", np.int64), "uint64_t": ("Q", np.uint64), "float": ("f", np.float32),
    "double": ("d", np.float64), "bool": ("?", np.bool_),
}
_FIELD = re.compile(r"^(?:(?P<type>\w+) )?(?P<name>\w+)(?:\[(?P<n>\d+)\])?$")


def _message(kind: str, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), ord(kind)) + payload


def _parse_fields(topic: str, fields: dict) -> list[tuple[str, str, int, np.ndarray]]:
    """(type, name, array size or 0, values (n,) or (n, size)) per field key
    ``"[type ]name[[size]]"`` (type default ``float``; ``timestamp`` is ``uint64_t``)."""
    out = []
    for key, values in fields.items():
        m = _FIELD.match(key)
        if m is None:
            raise ValueError(f"{topic}: bad field key {key!r}; expected '[type ]name[[size]]'")
        name, size = m["name"], int(m["n"] or 0)
        kind = m["type"] or ("uint64_t" if name == "timestamp" else "float")
        v = np.asarray(values, dtype=TYPES[kind][1])
        if (v.ndim, v.shape[1:]) != ((2, (size,)) if size else (1, ())):
            raise ValueError(f"{topic}.{key}: values of shape {v.shape}, expected (n, {size})" if size
                             else f"{topic}.{key}: values of shape {v.shape}, expected (n,)")
        out.append((kind, name, size, v))
    if not out or out[0][1] != "timestamp":
        raise ValueError(f"{topic}: the first field must be the timestamp")
    if len({v.shape[0] for *_, v in out}) != 1:
        raise ValueError(f"{topic}: fields of different lengths")
    return out


def write_ulog(path: str | PathLike[str], topics: dict, *, info: dict[str, str] | None = None) -> None:
    """Write a ULog of ``topics``.

    Parameters
    ----------
    path : str or path-like
    topics : dict
        ``{name: {field: values}}``, or ``{(name, instance): {field: values}}`` for a
        multi-instance topic (instances of one name share its format, so the same fields).
        The first field is ``"timestamp"`` (us, uint64); a field key is
        ``"[type ]name"`` or ``"[type ]name[size]"`` with values of shape (n,) or (n, size);
        the type is a ULog type (``float`` by default, ``double``, ``uint8_t`` ...).
    info : dict of str, optional
        'I' messages (``char[len] key``: value); default ``sys_name: workbench tests``.
    """
    parsed, formats = {}, {}
    for key, fields in topics.items():
        name, instance = key if isinstance(key, tuple) else (key, 0)
        parsed[name, instance] = _parse_fields(name, fields)
        fmt = ";".join(f"{kind}[{size}] {n}" if size else f"{kind} {n}" for kind, n, size, _ in parsed[name, instance])
        if formats.setdefault(name, fmt) != fmt:
            raise ValueError(f"{name}: instances with different fields")
    start = min(int(f[0][3][0]) for f in parsed.values() if f[0][3].size) if parsed else 0
    out = bytearray(MAGIC + bytes([1]) + struct.pack("<Q", start))
    out += _message("B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    for k, v in (info or {"sys_name": "workbench tests"}).items():
        key = f"char[{len(v.encode())}] {k}".encode()
        out += _message("I", bytes([len(key)]) + key + v.encode())
    for name, fmt in formats.items():
        out += _message("F", f"{name}:{fmt};".encode())
    records = []
    for msg_id, ((name, instance), fields) in enumerate(parsed.items()):
        out += _message("A", struct.pack("<BH", instance, msg_id) + name.encode())
        code = "<H" + "".join(TYPES[kind][0] * max(size, 1) for kind, _, size, _ in fields)
        stamps = np.maximum.accumulate(fields[0][3])  # time order, each topic's own order kept
        for i in range(fields[0][3].shape[0]):
            row = []
            for _, _, size, v in fields:
                row += v[i].tolist() if size else [v[i].item()]
            records.append((int(stamps[i]), msg_id, i, struct.pack(code, msg_id, *row)))
    for *_, payload in sorted(records):
        out += _message("D", payload)
    with open(path, "wb") as fh:
        fh.write(out)
