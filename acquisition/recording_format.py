"""Names and the raw-block codec of rigval's MCAP recording format (docs/recording-format.md).

The raw layer stores many frames of one bus per MCAP message as columns (protobuf message
`rigval.RawCanBlock` with `bytes` columns), so a reader turns a block into numpy arrays
without touching single frames. Writer and reader both take every name from here.
"""

import re

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from rigval.acquisition.raw_frames import RawFrames
from rigval.base.errors import RigvalError

FORMAT_VERSION = "1"
PROFILE = "rigval-can"
RAW_SCHEMA_NAME = "rigval.RawCanBlock"
RAW_TOPIC_PREFIX = "/can/"  # raw layer: /can/<bus>/raw ; decoded: /can/<bus>/<Message>
RAW_TOPIC_SUFFIX = "/raw"
DBC_MEDIA_TYPE = "application/x-dbc"
# The files a session attaches besides its DBCs (acquisition/attachments.py), by kind: the
# `session` record keeps `<kind>` = the file's name and `<kind>_attachment` = the attachment's
# name; a bus's DBCs are named by its `bus.<name>` record's `dbc` key.
SESSION_FILE_MEDIA_TYPES = {
    "signal_map": "application/toml",  # the signal map (acquisition/signal_map.py)
    "cycle": "rigval/cycle",  # drive cycle CSV
    "vehicle": "rigval/vehicle",  # vehicle TOML
    "motor_map": "rigval/motor-map",  # the motor-map CSV the vehicle TOML references
    "schedule": "rigval/schedule",  # shift schedule .toml or .csv
}
ATTACHMENT_KEY_SUFFIX = "_attachment"
SIGNAL_MAP_ATTACHMENT = "signal-map.toml"  # the signal map's attachment name (and file name)

# Metadata record names (Metadata.name) and the keys rigval writes.
SESSION_METADATA = "session"  # cycle, schedule, rig, operator, test, notes, host, ...
CYCLE_REPEATS_KEY = "cycle_repeats"  # session key: a range test drove `cycle` N times
# Session keys the rotation (rotation.py) writes into every file of a rotated session.
SEGMENT_KEY = "segment"  # 1, 2, ...
PREVIOUS_FILE_KEY = "previous_file"  # file name of the segment before (from segment 2 on)
SESSION_ID_KEY = "session_id"  # the same in every segment of one session
BUS_METADATA_PREFIX = "bus."  # bus.<name>: interface, channel, bitrate, fd, dbc, ...
BUS_STATS_PREFIX = "bus_stats."  # bus_stats.<name>: the bus's tally and statistics (bus_tally.py)
UNDECODABLE_PREFIX = "undecodable."  # bus_stats key: frames that do not fit that DBC message
BUS_TALLY_PREFIX = "bus_tally."  # previous format (read only): the tally in a record of its own
TALLY_VERSION_KEY = "tally_version"  # bus_stats key: present when the record holds a whole tally
DBC_STRICT_KEY = "dbc_strict"  # bus.<name> key: "false" when the DBCs were loaded leniently

_RAW_FIELDS = (  # (name, number, type) of rigval.RawCanBlock; documented in the spec
    ("bus", 1, "string"),
    ("first_sequence", 2, "uint64"),
    ("frame_count", 3, "uint32"),
    ("first_timestamp_ns", 4, "int64"),
    ("timestamp_delta_ns", 5, "bytes"),
    ("arbitration_id", 6, "bytes"),
    ("flags", 7, "bytes"),
    ("dlc", 8, "bytes"),
    ("length", 9, "bytes"),
    ("data", 10, "bytes"),
    ("device_timestamp_ns", 11, "bytes"),
)
_PB_TYPES = {
    "string": descriptor_pb2.FieldDescriptorProto.TYPE_STRING,
    "uint64": descriptor_pb2.FieldDescriptorProto.TYPE_UINT64,
    "uint32": descriptor_pb2.FieldDescriptorProto.TYPE_UINT32,
    "int64": descriptor_pb2.FieldDescriptorProto.TYPE_INT64,
    "bytes": descriptor_pb2.FieldDescriptorProto.TYPE_BYTES,
}


def raw_topic(bus: str) -> str:
    return f"{RAW_TOPIC_PREFIX}{bus}{RAW_TOPIC_SUFFIX}"


def decoded_topic(bus: str, message: str) -> str:
    return f"{RAW_TOPIC_PREFIX}{bus}/{message}"


SessionFiles = dict[str, tuple[str, bytes]]  # kind -> (file name, content)


def undecodable_counts(stats: dict[str, str]) -> dict[str, int]:
    """DBC message -> frames that do not fit it, from a `bus_stats.<bus>` record."""
    return {k.removeprefix(UNDECODABLE_PREFIX): int(v) for k, v in stats.items()
            if k.startswith(UNDECODABLE_PREFIX)}


def stored_stats(index) -> dict[str, dict[str, str]]:
    """Bus -> its stored `bus_stats.<bus>` record; a previous-format `bus_tally.<bus>` record
    is merged into it (its `version` read as TALLY_VERSION_KEY, its frame counts win)."""
    out: dict[str, dict[str, str]] = {}
    for m in index.metadata:
        if m.name.startswith(BUS_STATS_PREFIX):
            bus = m.name.removeprefix(BUS_STATS_PREFIX)
            out[bus] = {**dict(m.metadata), **out.get(bus, {})}
        elif m.name.startswith(BUS_TALLY_PREFIX):
            bus = m.name.removeprefix(BUS_TALLY_PREFIX)
            old = {(TALLY_VERSION_KEY if k == "version" else k): v for k, v in m.metadata.items()}
            out[bus] = {**out.get(bus, {}), **old}
    return out


def describe_undecodable(bus: str, counts: dict[str, int]) -> str:
    """One line naming the frames of `bus` that do not fit their DBC message."""
    parts = ", ".join(f"{n} {message}" for message, n in counts.items())
    return (f"{bus}: {sum(counts.values())} frames do not fit their DBC message ({parts}): "
            "kept in the raw layer, decoded only as far as they fit")


def check_bus_name(name: str) -> str:
    """Bus names become topic parts: letters, digits, '_' and '-' only."""
    if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", name):
        raise RigvalError(f"bad bus name {name!r}: use letters, digits, '_' or '-'")
    return name


def _raw_file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    fdp = descriptor_pb2.FileDescriptorProto(
        name="rigval/raw_can_block.proto", package="rigval", syntax="proto3"
    )
    msg = fdp.message_type.add(name="RawCanBlock")
    for name, number, kind in _RAW_FIELDS:
        msg.field.add(
            name=name, number=number, type=_PB_TYPES[kind],
            label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
        )
    return fdp


def raw_schema_data() -> bytes:
    """The FileDescriptorSet stored as the raw channel's MCAP schema."""
    return descriptor_pb2.FileDescriptorSet(file=[_raw_file_descriptor()]).SerializeToString()


_POOL = descriptor_pool.DescriptorPool()
_POOL.Add(_raw_file_descriptor())
RawCanBlock = message_factory.GetMessageClass(_POOL.FindMessageTypeByName(RAW_SCHEMA_NAME))


_INT32_MAX = np.iinfo(np.int32).max


def _pack_deltas(deltas: np.ndarray) -> bytes:
    """int32 LE when every delta fits (4 B/frame less to decompress), else int64 LE."""
    if deltas.size == 0 or (int(deltas.max()) <= _INT32_MAX and int(deltas.min()) >= -_INT32_MAX):
        return deltas.astype("<i4").tobytes()
    return deltas.astype("<i8").tobytes()


def encode_block(frames: RawFrames, first_sequence: int) -> bytes:
    """Serialise the frames of one bus (all rows) as a RawCanBlock."""
    n = len(frames)
    ts = frames.timestamp_ns.astype(np.int64, copy=False)
    deltas = np.diff(ts, prepend=ts[:1]) if n else ts
    length = frames.length.astype(np.uint8, copy=False)
    payload = frames.packed().tobytes()
    block = RawCanBlock(
        bus=frames.bus_names[0] if frames.bus_names else "",
        first_sequence=first_sequence,
        frame_count=n,
        first_timestamp_ns=int(ts[0]) if n else 0,
        timestamp_delta_ns=_pack_deltas(deltas),
        arbitration_id=frames.arbitration_id.astype("<u4").tobytes(),
        flags=frames.flags.astype(np.uint8).tobytes(),
        dlc=frames.dlc.astype(np.uint8).tobytes(),
        length=length.tobytes(),
        data=payload,
    )
    if frames.device_timestamp_ns is not None:
        block.device_timestamp_ns = frames.device_timestamp_ns.astype("<i8").tobytes()
    return block.SerializeToString()


def parse_raw_block(payload: bytes, where: str = "recording") -> RawCanBlock:
    """Parse one raw-layer message payload; a corrupt one is a one-line RigvalError."""
    block = RawCanBlock()
    try:
        block.ParseFromString(payload)
    except Exception:
        raise RigvalError(f"{where}: corrupt raw block") from None
    return block


def check_columns(block: RawCanBlock, where: str = "recording") -> None:
    """Every column of a parsed block holds frame_count entries (RigvalError otherwise)."""
    n = block.frame_count
    if ((len(block.timestamp_delta_ns) != 4 * n and len(block.timestamp_delta_ns) != 8 * n)
            or len(block.arbitration_id) != 4 * n or len(block.flags) != n
            or len(block.dlc) != n or len(block.length) != n
            or (block.device_timestamp_ns and len(block.device_timestamp_ns) != 8 * n)):
        raise RigvalError(f"{where}: raw block with inconsistent column sizes")


class DecodedBlock:
    """Columns of one RawCanBlock, data still packed (lengths say where each frame ends)."""

    __slots__ = ("bus", "first_sequence", "first_timestamp_ns", "timestamp_delta_ns",
                 "arbitration_id", "flags", "dlc", "length", "packed_data",
                 "device_timestamp_ns")

    def __init__(self, payload: bytes, where: str = "recording"):
        block = parse_raw_block(payload, where)
        check_columns(block, where)
        n = block.frame_count
        self.bus = block.bus
        self.first_sequence = block.first_sequence
        packed_deltas = block.timestamp_delta_ns
        width = 4 if len(packed_deltas) == 4 * n else 8  # the byte length says which
        deltas = np.frombuffer(packed_deltas, "<i4" if width == 4 else "<i8")
        self.timestamp_delta_ns = deltas
        self.first_timestamp_ns = block.first_timestamp_ns
        self.arbitration_id = np.frombuffer(block.arbitration_id, "<u4")
        self.flags = np.frombuffer(block.flags, np.uint8)
        self.dlc = np.frombuffer(block.dlc, np.uint8)
        self.length = np.frombuffer(block.length, np.uint8)
        self.packed_data = np.frombuffer(block.data, np.uint8)
        dev = block.device_timestamp_ns
        self.device_timestamp_ns = np.frombuffer(dev, "<i8") if dev else None
        if int(self.length.sum(dtype=np.int64)) != self.packed_data.size:
            raise RigvalError(f"{where}: raw block with inconsistent column sizes")

    @property
    def timestamp_ns(self) -> np.ndarray:
        """Absolute frame times (the first delta of a block is 0 by definition)."""
        d = self.timestamp_delta_ns
        return np.cumsum(d, dtype=np.int64) + (self.first_timestamp_ns - (int(d[0]) if d.size else 0))

