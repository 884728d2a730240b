"""Verification results cached by a hash of the configuration (and of the code proving it).

``Shield(config, verified=True)`` must not run z3 for a minute every time a shield is built:
the verdict of a configuration is stored as JSON under the user cache folder
(``$RARL_SAFE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/rarl-safe/verify``, else
``~/.cache/rarl-safe/verify``). The key hashes the configuration, the per-lemma timeout, the
z3 version and the source of ``rarl_safe.shield`` and ``rarl_safe.verify``, so a change of
the shield or of the proofs is never answered from a stale entry.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import z3

from rarl_safe._config import config_to_dict
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.verify.report import write_atomic
from rarl_safe.verify.run import DEFAULT_TIMEOUT_S, VerifyReport, verify_config

_PACKAGES = ("shield", "verify")


class VerificationError(ValueError):
    """A configuration whose proof does not pass (the message names the failing lemmas)."""


def cache_dir() -> Path:
    """Where verdicts are cached (see the module docstring)."""
    if os.environ.get("RARL_SAFE_CACHE_DIR"):
        return Path(os.environ["RARL_SAFE_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rarl-safe" / "verify"


def _source_digest() -> str:
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((root / package).glob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def config_key(cfg: ShieldConfig, timeout_s: float = DEFAULT_TIMEOUT_S) -> str:
    """Hash of everything the verdict depends on."""
    payload = {
        "config": config_to_dict(cfg),
        "timeout_s": timeout_s,
        "z3": z3.get_version_string(),
        "source": _source_digest(),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:32]


def cached_verdict(cfg: ShieldConfig, timeout_s: float = DEFAULT_TIMEOUT_S) -> dict[str, Any]:
    """The verdict of ``cfg``: from the cache, or computed (all lemmas) and stored.

    Verification stops at the first failing lemma (enough to refuse the configuration; run
    ``rarl-safe verify`` for all of them). Returns ``{"key", "proved", "complete", "lemmas":
    [{"name", "result", "reason", "counterexample"}], "cached": bool}``.
    """
    key = config_key(cfg, timeout_s)
    path = cache_dir() / f"{key}.json"
    if path.exists():
        try:
            verdict: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
            if verdict.get("key") == key:
                return {**verdict, "cached": True}
        except (OSError, json.JSONDecodeError):
            pass  # a damaged entry is recomputed and overwritten
    report = verify_config(cfg, timeout_s, stop_at_failure=True)
    path = store_verdict(cfg, report)
    return {**json.loads(path.read_text(encoding="utf-8")), "cached": False}


def store_verdict(cfg: ShieldConfig, report: VerifyReport) -> Path:
    """Store the verdict of ``report`` (a verification of ``cfg``) under its cache key."""
    key = config_key(cfg, report.timeout_s)
    verdict = {
        "key": key,
        "proved": report.proved,
        "refused": list(report.refused),
        "complete": report.complete,
        "seconds": report.seconds,
        "lemmas": [
            {
                "name": r.name,
                "result": r.result,
                "reason": r.reason,
                "counterexample": r.counterexample,
            }
            for r in report.lemmas
        ],
    }
    path = cache_dir() / f"{key}.json"
    write_atomic(path, json.dumps(verdict, indent=2, default=str) + "\n")
    return path


def require_verified(cfg: ShieldConfig, timeout_s: float = DEFAULT_TIMEOUT_S) -> dict[str, Any]:
    """Raise :class:`VerificationError` naming every failing lemma unless ``cfg`` is PROVED."""
    verdict = cached_verdict(cfg, timeout_s)
    if not verdict["proved"]:
        failing = [x for x in verdict["lemmas"] if x["result"] != "PROVED"]
        parts = [f"outside its declared range: {text}" for text in verdict.get("refused", [])]
        parts += [
            f"{x['name']} {x['result']}"
            + (f" (counterexample {x['counterexample']})" if x["counterexample"] else "")
            + (f" ({x['reason']})" if x["reason"] and not x["counterexample"] else "")
            for x in failing
        ]
        detail = "; ".join(parts)
        raise VerificationError(
            f"Shield(verified=True): the configuration does not pass `rarl-safe verify`: {detail}"
        )
    return verdict
