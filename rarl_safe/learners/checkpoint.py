"""Checkpoint files that are refused when they are not what was written.

Layout: one header line (:data:`MAGIC`), one JSON line ``{"schema_version", "payload_bytes",
"sha256"}`` and the payload, ``torch.save`` of the state (loaded with ``weights_only=True``).
:func:`load_checkpoint` raises :class:`CheckpointError`, naming the file, when the header is
missing (another program's file, or one from before the header), the schema version is not
:data:`SCHEMA_VERSION`, the payload is shorter or longer than recorded (truncated), its
SHA-256 differs (flipped bytes) or it does not unpickle. What the payload means (the spec, the
step counters within the budget, finite weights) is checked by the trainer that restores it
(:meth:`rarl_safe.learners.run.Trainer.restore`).
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path
from typing import Any

import torch

from rarl_safe._io import write_atomic

MAGIC = b"rarl-safe checkpoint\n"
#: Version of the payload's layout; bump it when the trainer's state changes shape.
SCHEMA_VERSION = 1


class CheckpointError(ValueError):
    """A corrupted, truncated or inconsistent checkpoint; the message names its path."""


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """Write ``state`` with its checksum, atomically."""
    buf = io.BytesIO()
    torch.save(state, buf)
    payload = buf.getvalue()
    header = {"schema_version": SCHEMA_VERSION, "payload_bytes": len(payload),
              "sha256": hashlib.sha256(payload).hexdigest()}

    def writer(tmp: Path) -> None:
        with tmp.open("wb") as fh:
            fh.write(MAGIC + json.dumps(header).encode() + b"\n" + payload)

    write_atomic(Path(path), writer)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """The state written by :func:`save_checkpoint`; :class:`CheckpointError` otherwise."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise CheckpointError(f"checkpoint {path}: cannot be read ({err.strerror})") from None
    if not raw.startswith(MAGIC):
        raise CheckpointError(f"checkpoint {path}: no rarl-safe checkpoint header (another "
                              "program's file, or written before checkpoints had checksums); "
                              "start over with --no-resume")
    head, sep, payload = raw[len(MAGIC):].partition(b"\n")
    try:
        header = json.loads(head) if sep else None
    except ValueError:
        header = None
    if not isinstance(header, dict) or not {"schema_version", "payload_bytes", "sha256"} \
            <= set(header):
        raise CheckpointError(f"checkpoint {path}: damaged header {head[:80]!r}")
    if header["schema_version"] != SCHEMA_VERSION:
        raise CheckpointError(f"checkpoint {path}: schema version {header['schema_version']!r}, "
                              f"this version reads {SCHEMA_VERSION}")
    if len(payload) != header["payload_bytes"]:
        raise CheckpointError(f"checkpoint {path}: truncated or padded: {len(payload)} payload "
                              f"bytes, the header says {header['payload_bytes']}")
    digest = hashlib.sha256(payload).hexdigest()
    if digest != header["sha256"]:
        raise CheckpointError(f"checkpoint {path}: checksum mismatch (SHA-256 {digest[:16]}..., "
                              f"recorded {str(header['sha256'])[:16]}...): corrupted")
    try:
        state = torch.load(io.BytesIO(payload), weights_only=True)
    except Exception as err:  # unpickling errors come in many types
        raise CheckpointError(f"checkpoint {path}: payload does not load ({err})") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"checkpoint {path}: payload is a {type(state).__name__}, "
                              "expected a dict")
    return state
