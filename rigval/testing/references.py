"""Reference recordings of tests: `references/<name>.mcap` next to the test file, with a
manifest (`<name>.manifest.json`) of the inputs' hashes and rigval's version; rewritten
from the capture under `pytest --rigval-update-refs`, as openpilot's `--update-refs`."""

import hashlib
import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import rigval
from rigval.base.errors import RigvalError

REFERENCES_DIR = "references"


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@dataclass
class Reference:
    """A test's reference `name` under `directory`; `update`: rewrite it from the capture
    instead of comparing (`--rigval-update-refs`). `updated` says whether it was."""

    name: str
    directory: Path
    update: bool = False
    updated: bool = field(default=False, init=False)

    def __post_init__(self):
        if not self.name or Path(self.name).name != self.name or self.name.startswith("."):
            raise RigvalError(f"rigval_reference: {self.name!r} must be a plain file name")

    @property
    def path(self) -> Path:
        return self.directory / f"{self.name}.mcap"

    @property
    def manifest_path(self) -> Path:
        return self.directory / f"{self.name}.manifest.json"

    def manifest(self) -> dict:
        """The manifest written with the reference ({} if there is none)."""
        try:
            return json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return {}
        except (OSError, ValueError) as exc:
            raise RigvalError(f"{self.manifest_path}: unreadable manifest: {exc}") from None

    def write(self, captured) -> None:
        """Make `captured` (a Captured) the reference, with its manifest."""
        self.directory.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(captured.path, self.path)
        manifest = {"reference": self.path.name, "sha256": file_sha256(self.path),
                    "rigval_version": rigval.__version__,
                    "inputs": input_hashes(captured)}
        self.manifest_path.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
        self.updated = True

    def prepare(self, actual) -> list[str]:
        """Before comparing `actual` with this reference: rewrite it if updating; else check
        it exists and return notes on what changed since it was written."""
        if self.update:
            if not hasattr(actual, "inputs"):
                raise RigvalError(f"--rigval-update-refs: reference {self.name!r} can only be "
                                  "written from a capture (Replay.captured())")
            self.write(actual)
            return [f"reference {self.path} rewritten (--rigval-update-refs)"]
        if not self.path.is_file():
            raise AssertionError(f"reference {self.path} does not exist: run pytest "
                                 "--rigval-update-refs to write it from this capture")
        return self._changes(actual)

    def _changes(self, actual) -> list[str]:
        manifest = self.manifest()
        notes = []
        if manifest.get("sha256") and manifest["sha256"] != file_sha256(self.path):
            notes.append(f"note: {self.path} changed since its manifest was written")
        old = manifest.get("inputs", {})
        new = input_hashes(actual) if hasattr(actual, "inputs") else {}
        changed = sorted(k for k in new if k in old and old[k] != new[k])
        if changed:
            notes.append(f"note: input(s) changed since the reference was written: "
                         f"{', '.join(changed)} (rigval {manifest.get('rigval_version')})")
        return notes


def input_hashes(captured) -> dict[str, str]:
    """File name -> sha256 of each recording the capture replayed."""
    return {Path(p).name: file_sha256(Path(p)) for p in captured.inputs}
