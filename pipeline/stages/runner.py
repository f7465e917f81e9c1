"""The stage runner: a stage, its cache key, the manifest and the code version.

Each stage has a key, the SHA-256 of its name, the code version (package
version + the source of the modules it runs), its slice of the configuration
and the SHA-256 of each input file. ``manifest.json`` in the processed folder
records the key and the hashes of the outputs; a stage reruns only when its
key changed or one of its outputs is missing or altered. Outputs are written
atomically (:mod:`pipeline.ioutil`) and the manifest is updated after each
stage, so a failing stage leaves the previous outputs in place.

A stage may run in another process than the rest of its run (a campaign
runs a run's two tracking stages as tasks of their own): that runner leaves
the manifest alone (``save=False``) and hands back what it did
(:meth:`Runner.handover`); the runner of the rest records it
(:meth:`Runner.adopt`), so one process at a time writes a run's manifest.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from pipeline import __version__
from pipeline.errors import InputError, WaterEntryError
from pipeline.ioutil import sha256_file, write_json

MANIFEST = "manifest.json"
MANIFEST_VERSION = 1


@dataclass
class Stage:
    """One pipeline step.

    ``inputs``: label -> file (hashed into the key); ``config``: the JSON-able
    slice of the configuration it depends on; ``modules``: modules whose source
    is hashed into the code version; ``outputs``: label -> file it writes;
    ``run``: the function that writes the outputs (atomically).
    ``optional``: label -> file hashed into the key only when it exists (an
    output of a stage that may not apply); ``applies``: asked just before the
    stage would run, once its inputs exist; when it says no, the stage's old
    outputs are removed and it is skipped.
    """

    name: str
    inputs: dict[str, Path]
    config: dict
    modules: list[str]
    outputs: dict[str, Path]
    run: Callable[[], None]
    optional: dict[str, Path] = field(default_factory=dict)
    applies: Callable[[], bool] | None = None


_SOURCE_HASHES: dict[str, str] = {}


def module_source_hash(name: str) -> str:
    """SHA-256 of a module's source (a package: all its .py files), without importing it."""
    if name in _SOURCE_HASHES:
        return _SOURCE_HASHES[name]
    spec = importlib.util.find_spec(name)
    h = hashlib.sha256()
    if spec is None or spec.origin is None:
        h.update(b"missing")
    else:
        origin = Path(spec.origin)
        files = (sorted(origin.parent.rglob("*.py")) if origin.name == "__init__.py"
                 else [origin])
        for f in files:
            h.update(f.relative_to(origin.parent).as_posix().encode())
            h.update(f.read_bytes())
        if origin.name == "__init__.py":
            for f in sorted(origin.parent.rglob("*.html")) + sorted(origin.parent.rglob("*.csv")):
                h.update(f.read_bytes())
    _SOURCE_HASHES[name] = h.hexdigest()
    return _SOURCE_HASHES[name]


def code_version(modules: list[str]) -> str:
    h = hashlib.sha256(__version__.encode())
    for m in sorted(modules):
        h.update(m.encode())
        h.update(module_source_hash(m).encode())
    return h.hexdigest()[:16]


def _json_default(o):
    if isinstance(o, Path):
        return o.name
    if dataclasses.is_dataclass(o):
        return dataclasses.asdict(o)
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def canonical_json(obj) -> str:
    return json.dumps(obj, sort_keys=True, default=_json_default, separators=(",", ":"))


def clean_json(obj):
    """Replace NaN/inf by None and numpy scalars by Python numbers, recursively."""
    if isinstance(obj, dict):
        return {str(k): clean_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return clean_json(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


class Runner:
    """Runs stages in order with caching; keeps ``manifest.json`` up to date
    (``save=False``: in memory only, for :meth:`handover`)."""

    def __init__(self, processed: Path, root: Path, force: bool = False, quiet: bool = False,
                 log=None, save: bool = True):
        self.processed = processed
        self.save = save
        self.root = root
        self.force = force
        self.quiet = quiet
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.ran: list[str] = []
        self.cached: list[str] = []
        self.skipped: list[str] = []
        self.timings: dict[str, float] = {}
        self._hashes: dict[Path, str] = {}
        self.manifest = self._load_manifest()

    def _load_manifest(self) -> dict:
        p = self.processed / MANIFEST
        try:
            m = json.loads(p.read_text(encoding="utf-8"))
            if m.get("version") == MANIFEST_VERSION and isinstance(m.get("stages"), dict):
                return m
        except (OSError, ValueError):
            pass
        return {"version": MANIFEST_VERSION, "stages": {}}

    def file_hash(self, path: Path) -> str:
        if path not in self._hashes:
            self._hashes[path] = sha256_file(path)
        return self._hashes[path]

    def _inputs(self, st: Stage) -> dict[str, Path]:
        return {**st.inputs, **{k: p for k, p in st.optional.items() if p.is_file()}}

    def key(self, st: Stage) -> str:
        h = hashlib.sha256()
        h.update(st.name.encode())
        h.update(code_version(st.modules).encode())
        h.update(canonical_json(st.config).encode())
        inputs = self._inputs(st)
        for label in sorted(inputs):
            p = inputs[label]
            if not p.is_file():
                raise InputError(f"stage {st.name}: input file not found: {p}")
            h.update(label.encode())
            h.update(self.file_hash(p).encode())
        return h.hexdigest()

    def up_to_date(self, st: Stage, key: str) -> bool:
        if self.force:
            return False
        entry = self.manifest["stages"].get(st.name)
        if not entry or entry.get("key") != key:
            return False
        outs = entry.get("outputs", {})
        for label, p in st.outputs.items():
            if label not in outs or not p.is_file():
                return False
            if self.file_hash(p) != outs[label]:
                return False
        return True

    def skip(self, st: Stage) -> None:
        """A stage that does not apply: its old outputs go, and its manifest entry."""
        for p in st.outputs.values():
            p.unlink(missing_ok=True)
            self._hashes.pop(p, None)
        if self.manifest["stages"].pop(st.name, None) is not None:
            self._save()
        self.skipped.append(st.name)

    def _save(self) -> None:
        if self.save:
            write_json(self.processed / MANIFEST, self.manifest)

    def handover(self) -> dict:
        """What this runner did, as plain values (it travels between processes): the
        stages run, cached and skipped, their timings, and the manifest entries of
        those run (None: removed, for those skipped)."""
        return {"ran": list(self.ran), "cached": list(self.cached),
                "skipped": list(self.skipped), "timings": dict(self.timings),
                "entries": {**{n: self.manifest["stages"][n] for n in self.ran},
                            **{n: None for n in self.skipped}}}

    def adopt(self, done: dict) -> None:
        """Record the stages another runner of this processed folder ran (its
        :meth:`handover`) as if run here, and write the manifest."""
        for name, entry in done["entries"].items():
            if entry is None:
                self.manifest["stages"].pop(name, None)
            else:
                self.manifest["stages"][name] = entry
        self.ran += done["ran"]
        self.cached += done["cached"]
        self.skipped += done["skipped"]
        self.timings.update(done["timings"])
        if done["entries"]:
            self._save()

    def run(self, st: Stage) -> bool:
        """Run one stage unless up to date or not applying; returns True when it ran."""
        if st.applies is not None and not st.applies():
            self.skip(st)
            return False
        key = self.key(st)
        if self.up_to_date(st, key):
            self.cached.append(st.name)
            return False
        t0 = time.perf_counter()
        try:
            st.run()
        except WaterEntryError as exc:
            msg = str(exc)
            if not msg.startswith(f"stage {st.name}"):
                msg = f"stage {st.name}: {msg}"
            raise type(exc)(msg) from None
        except (OSError, ValueError) as exc:
            raise InputError(f"stage {st.name}: {exc}") from None
        self.timings[st.name] = time.perf_counter() - t0
        for p in st.outputs.values():
            self._hashes.pop(p, None)
            if not p.is_file():
                raise WaterEntryError(f"stage {st.name}: did not write {p.name}")
        inputs = self._inputs(st)
        self.manifest["stages"][st.name] = {
            "key": key,
            "code_version": code_version(st.modules),
            "inputs": {k: self.file_hash(p) for k, p in sorted(inputs.items())},
            "outputs": {k: self.file_hash(p) for k, p in sorted(st.outputs.items())},
        }
        self._save()
        self.ran.append(st.name)
        if not self.quiet:
            self.log(f"  {st.name}: {self.timings[st.name]:.2f} s")
        return True
