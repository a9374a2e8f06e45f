"""One JSON file per completed trial, written atomically; resuming reads them back.

A trial file is ``<dir>/<trial id>.json``.  It is valid when it parses, is a mapping with every
key of :data:`REQUIRED`, names the trial it is stored under and carries the run's fingerprint
(the parts of the config that decide a trial's outcome).  Anything else — half a file, garbage,
another trial, a run with another reasoner — is reported as invalid and the trial is run again.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from graspaff.data import write_atomic
from graspaff.trials.plan import TrialSpec

#: Bumped when the trial record changes incompatibly.
RECORD_VERSION = 3
REQUIRED = (
    "id",
    "class",
    "shape_context",
    "scene",
    "seed",
    "detection",
    "d_h",
    "grasp",
    "fingerprint",
    "version",
)
#: Config keys whose values decide a trial's outcome.
FINGERPRINT_KEYS = (
    "reasoner",
    "features",
    "dataset",
    "perception",
    "regions",
    "select",
    "grasp_pose",
    "robot",
    "ik",
    "send",
    "tries",
    "seed",
    "affordance",
)


def fingerprint(cfg: DictConfig, compare: Iterable[str] = (), protocol: str = "zero_shot") -> str:
    """A short hash of the outcome-deciding config, with the experiment's ``compare`` KBs and
    ``protocol`` (a trial builds its own scene, with that scene's defaults, so ``scene`` is not
    part of it)."""
    parts: dict[str, Any] = {}
    for key in FINGERPRINT_KEYS:
        node = cfg.get(key)
        parts[key] = (
            OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node
        )
    send = parts.get("send")
    if isinstance(send, dict):
        parts["send"] = {k: v for k, v in send.items() if k != "output_dir"}
    parts["compare"] = list(compare)
    parts["protocol"] = protocol
    parts["version"] = RECORD_VERSION
    blob = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class Scan:
    """What :meth:`TrialStore.scan` found: valid records by trial id, and the invalid files."""

    done: dict[str, dict[str, Any]] = field(default_factory=dict)
    invalid: dict[str, str] = field(default_factory=dict)  # trial id -> why


class TrialStore:
    """The trial files of one run (or shard) in ``root``."""

    def __init__(self, root: Path, fingerprint: str) -> None:
        self.root = Path(root)
        self.fingerprint = fingerprint

    def path(self, spec: TrialSpec) -> Path:
        return self.root / f"{spec.id}.json"

    def write(self, record: Mapping[str, Any]) -> None:
        write_atomic(
            self.root / f"{record['id']}.json", json.dumps(record, indent=1, default=float)
        )

    def check(self, spec: TrialSpec) -> dict[str, Any] | str | None:
        """The stored record of ``spec``; a reason string when the file is invalid; None when
        there is no file."""
        path = self.path(spec)
        if not path.exists():
            return None
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError) as exc:
            return f"unreadable ({exc})"
        except ValueError as exc:
            return f"corrupt or partial JSON ({exc})"
        if not isinstance(data, dict):
            return "not a JSON object"
        if missing := [k for k in REQUIRED if k not in data]:
            return f"missing keys {missing}"
        if data["id"] != spec.id or data["seed"] != spec.seed:
            return f"holds trial {data['id']!r} (seed {data['seed']}), not {spec.id!r}"
        if data["version"] != RECORD_VERSION:
            return f"record version {data['version']}, expected {RECORD_VERSION}"
        if data["fingerprint"] != self.fingerprint:
            return "written by a run with another config (fingerprint differs)"
        return data

    def scan(self, specs: Iterable[TrialSpec]) -> Scan:
        out = Scan()
        for spec in specs:
            got = self.check(spec)
            if isinstance(got, dict):
                out.done[spec.id] = got
            elif isinstance(got, str):
                out.invalid[spec.id] = got
        return out
