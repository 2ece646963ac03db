"""One attachment mechanism for every file a recording carries: its DBCs, its signal map and
the session's simulation inputs (cycle, vehicle, motor map, schedule).

`attach` writes one: under its file name (a clash gets `name-2.ext`), with its kind's media
type. A record names it: a bus's DBCs by the `bus.<name>` record's `dbc` key (comma-separated),
every other kind by the `session` record's `<kind>` (the file's name) and `<kind>_attachment`
(the attachment's name). `attached_text` reads one back. Every kind is UTF-8 text: a file that
is not is a one-line RigvalError naming the file and the attachment, on writing as on reading.
A recording of the previous format names no signal map: it is found by its fixed attachment
name (docs/recording-format.md, "Attachments").
"""

import functools
from pathlib import Path

from cantools.database.can import Database

from rigval.acquisition.dbc import load_dbc_text, load_dbc_texts
from rigval.acquisition.recording_format import (
    ATTACHMENT_KEY_SUFFIX,
    BUS_METADATA_PREFIX,
    DBC_MEDIA_TYPE,
    DBC_STRICT_KEY,
    SESSION_FILE_MEDIA_TYPES,
    SESSION_METADATA,
    SIGNAL_MAP_ATTACHMENT,
)
from rigval.acquisition.recording_index import scan
from rigval.base.errors import RigvalError

MEDIA_TYPES = {"dbc": DBC_MEDIA_TYPE, **SESSION_FILE_MEDIA_TYPES}  # kind -> media type
SIMULATION_KINDS = ("cycle", "vehicle", "motor_map", "schedule")  # what the simulator reads


def attachment_kind(media_type: str) -> str:
    """What an attachment is, from its media type: dbc, signal_map, cycle, ... (else the type)."""
    kinds = {v: k for k, v in MEDIA_TYPES.items()}
    return kinds.get(media_type, media_type)


def _label(kind: str) -> str:
    return "DBC" if kind == "dbc" else kind.replace("_", " ")


def _text(data: bytes, what: str) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise RigvalError(f"{what} is not UTF-8 text") from None


def attach(writer, kind: str, file_name: str, content: bytes | str) -> str:
    """Attach a file of `kind` (dbc, signal_map, cycle, ...) to the recording `writer` writes
    (`RecordingWriter.attach_file`) and return its attachment name; RigvalError if it is not
    UTF-8 text."""
    data = content.encode("utf-8") if isinstance(content, str) else bytes(content)
    _text(data, f"{file_name}: {_label(kind)} file")
    return writer.attach_file(file_name, data, MEDIA_TYPES[kind])


def attached_text(index, kind: str, name: str) -> str:
    """The text of attachment `name` (a file of `kind`) of a scanned recording (`scan`);
    a missing or non-UTF-8 one is a one-line RigvalError."""
    where = f"{index.path}: {_label(kind)} attachment {name!r}"
    for attachment in index.attachments:
        if attachment.name == name:
            return _text(bytes(attachment.data), where)
    raise RigvalError(f"{where} is missing")


def session_attachments(index, session: dict[str, str] | None = None,
                        kinds: tuple[str, ...] = tuple(SESSION_FILE_MEDIA_TYPES)
                        ) -> dict[str, tuple[str, str]]:
    """Kind -> (file name, text) of the files of `kinds` a scanned recording attaches, named
    by its `session` record (`session`: that record, if read already)."""
    if session is None:
        session = next((dict(m.metadata) for m in index.metadata
                        if m.name == SESSION_METADATA), {})
    out = {}
    for kind in kinds:
        name = session.get(kind + ATTACHMENT_KEY_SUFFIX)
        if not name and kind == "signal_map" and any(  # the previous format: by its name
                a.name == SIGNAL_MAP_ATTACHMENT for a in index.attachments):
            name = SIGNAL_MAP_ATTACHMENT
        if name:
            out[kind] = (session.get(kind) or name, attached_text(index, kind, name))
    return out


def read_attachments(path: str | Path) -> dict[str, bytes]:
    """Attachments by name, as stored (every kind)."""
    return {a.name: bytes(a.data) for a in scan(path).attachments}


@functools.lru_cache(maxsize=16)
def _parsed_dbc(text: str, where: str, strict: bool) -> Database:
    """DBC text -> Database, parsed once per distinct text (a batch shares one rig.dbc and
    parsing costs ~0.1 s). Readers never mutate the Database."""
    return load_dbc_text(text, where, strict=strict)


def bus_dbcs(index) -> dict[str, Database]:
    """Bus name -> the cantools Database of the DBC file(s) attached for that bus, from a
    scanned recording (`scan(path)`), parsed as strictly as when it was written (`dbc_strict`);
    a bus with one DBC shares a cached parse."""
    out: dict[str, Database] = {}
    for m in index.metadata:
        if not m.name.startswith(BUS_METADATA_PREFIX):
            continue
        names = [n for n in m.metadata.get("dbc", "").split(",") if n]
        if not names:
            continue
        texts = [(f"{index.path}:{n}", attached_text(index, "dbc", n)) for n in names]
        strict = m.metadata.get(DBC_STRICT_KEY) != "false"
        if len(texts) == 1:
            db = _parsed_dbc(texts[0][1], texts[0][0], strict)
        else:  # several DBCs on one bus: merged into a fresh Database, not cached
            db = load_dbc_texts(texts, strict=strict)
        out[m.name.removeprefix(BUS_METADATA_PREFIX)] = db
    return out


def read_bus_dbcs(path: str | Path) -> dict[str, Database]:
    """Bus name -> the cantools Database of the DBC file(s) attached for that bus."""
    return bus_dbcs(scan(path))
