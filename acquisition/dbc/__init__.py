"""The rig's CAN database (`rig.dbc`) and the DBC -> canonical-signal mapping.

Every DBC signal may carry the attribute `CanonicalName` naming its signal in
`rigval/signals.py`; since the DBC is attached to each recording, the mapping travels with
the data. DBCs are parsed by cantools only.
"""

from pathlib import Path

import cantools
from cantools.database.can import Database

from rigval.base.errors import RigvalError

CANONICAL_ATTRIBUTE = "CanonicalName"


def rig_dbc_path() -> Path:
    """Path of the shipped `rig.dbc`."""
    return Path(__file__).resolve().parent / "rig.dbc"


def load_dbc(path_or_text: str | Path, *, name: str | None = None) -> Database:
    """Load a DBC from a path or from DBC text; RigvalError (one line) if missing or invalid.

    A `str` containing a newline is taken as DBC text, anything else as a path. `name` is
    used in error messages for text input.
    """
    if isinstance(path_or_text, str) and "\n" in path_or_text:
        return load_dbc_text(path_or_text, name or "DBC text")
    path = Path(path_or_text)
    if not path.is_file():
        raise RigvalError(f"DBC file not found: {path}")
    return load_dbc_text(read_dbc_text(path), str(path))


def read_dbc_text(path: str | Path) -> str:
    """The text of a DBC file (DBC files are usually cp1252); RigvalError if unreadable."""
    try:
        return Path(path).read_bytes().decode("cp1252", errors="replace")
    except OSError as exc:
        raise RigvalError(f"cannot read DBC file {path}: {exc.strerror}") from None


def load_dbc_text(text: str, name: str = "DBC text") -> Database:
    """Parse DBC text; `name` (a file name) is used in the one-line error."""
    try:
        db = cantools.database.load_string(text, database_format="dbc", strict=True)
    except Exception as exc:  # cantools raises several parser error types
        raise RigvalError(f"{name}: invalid DBC: {_one_line(exc)}") from None
    if not db.messages:
        raise RigvalError(f"{name}: invalid DBC: no messages (BO_) found")
    return db


def canonical_names(db: Database) -> dict[tuple[str, str], str]:
    """(message name, signal name) -> canonical signal name, for signals carrying one."""
    out: dict[tuple[str, str], str] = {}
    for message in db.messages:
        for sig in message.signals:
            attrs = sig.dbc.attributes if sig.dbc is not None else {}
            attr = attrs.get(CANONICAL_ATTRIBUTE)
            if attr is not None and attr.value:
                out[(message.name, sig.name)] = str(attr.value)
    return out


def _one_line(exc: Exception) -> str:
    text = " ".join(str(exc).split())
    return text[:300] if text else type(exc).__name__
