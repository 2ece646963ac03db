"""What the code under test sent during a replay, kept as python-can Messages on the replay
clock and written as a rigval recording (MCAP) that decodes with the session's DBC."""

import math
from dataclasses import dataclass, field
from pathlib import Path

import can

from rigval.acquisition.can_messages import frames_from_messages
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_reader import bus_config
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.session_files import SessionFiles
from rigval.testing.signals import Signals, dbcs_for, decode_signals

CAPTURE_METADATA = {"rig": "rigval.testing", "source": "captured from the code under test"}


class _FixedTimeWriter(RecordingWriter):
    """A RecordingWriter whose attachments carry the capture's start time, not the wall
    clock, so two runs of one test write the same bytes."""

    def __init__(self, path, attachment_time_ns: int):
        self._attachment_time_ns = attachment_time_ns
        super().__init__(path, chunk_s=math.inf)

    def add_attachment(self, name: str, data: bytes, media_type: str) -> None:
        self._guard(lambda: self._w.add_attachment(name, media_type, data,
                                                   self._attachment_time_ns))


def session_dbc_texts(session: SessionFiles) -> dict[str, list[tuple[str, str]]]:
    """Bus name -> (file name, text) of each DBC the session attaches for it."""
    index = session.first_index
    attachments = {a.name: bytes(a.data).decode("utf-8", "replace") for a in index.attachments}
    return {bus: [(n, attachments[n]) for n in config.get("dbc", "").split(",")
                  if n in attachments]
            for bus, config in bus_config(index).items()}


@dataclass
class Captured:
    """A replay's capture: the recording at `path`, its frames, the time zero of the replay
    (`origin_s`, the session's first frame) and the session's files (`inputs`)."""

    path: Path
    frames: RawFrames
    origin_s: float
    inputs: list[Path]
    session: SessionFiles = field(repr=False)

    def __len__(self) -> int:
        return len(self.frames)

    def signals(self, dbc=None, names=None) -> Signals:
        """The captured frames decoded with the session's DBC per bus, or `dbc` (a path,
        DBC text or a cantools Database) for all of them."""
        dbcs = dbcs_for(self.session.bus_dbcs(), self.frames.bus_names, dbc, str(self.path))
        return decode_signals(self.frames, dbcs, self.origin_s, names, str(self.path))


def write_capture(path: Path, messages: dict[str, list[can.Message]], session: SessionFiles,
                  origin_ns: int) -> Captured:
    """Write the Messages captured per bus as a recording at `path` (the session's DBCs
    attached; no wall clock, so the same Messages give the same bytes)."""
    texts = session_dbc_texts(session)
    parts = [frames_from_messages(msgs, bus) for bus, msgs in messages.items() if msgs]
    frames = (RawFrames.concat(parts) if parts else frames_from_messages([], next(iter(messages))))
    with _FixedTimeWriter(path, origin_ns) as writer:
        writer.add_session_metadata(CAPTURE_METADATA | {"session": session.stem})
        for bus in messages:
            writer.add_bus(bus, dbcs=texts.get(bus, ()))
        for part in parts:
            writer.write_frames(part)
    return Captured(Path(path), frames, origin_ns / 1e9, list(session.paths), session)
