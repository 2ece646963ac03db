"""The decoded layer: one protobuf message type per DBC message, encoded with numpy.

Each DBC message becomes a proto2 message whose `optional double` fields are its signals
(field numbers in DBC order), so Foxglove and Rerun plot them; a multiplexed signal absent
from a frame is simply not present. Every field is a wire-type-1 (64-bit) field, so a frame's
payload is tag + 8 bytes per present signal: all frames of one multiplexer page share a
layout and are encoded in one numpy operation.
"""

from dataclasses import dataclass

import numpy as np
from cantools.database.can import Message as DbcMessage
from google.protobuf import descriptor_pb2

from rigval.acquisition.signal_decoder import DecodedMessage


def _sanitize(name: str) -> str:
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in name)
    return out if out and not out[0].isdigit() else f"_{out}"


def _tag(number: int) -> bytes:
    value, out = (number << 3) | 1, bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


@dataclass
class DecodedSchema:
    """Schema of one DBC message's decoded channel."""

    full_name: str
    data: bytes  # serialized FileDescriptorSet
    fields: list[str]  # signal names in field-number order (field number = index + 1)


def message_schema(package: str, message: DbcMessage) -> DecodedSchema:
    """The protobuf schema (FileDescriptorSet) of the decoded channel of `message`."""
    pkg = ".".join(_sanitize(p) for p in package.split("."))
    name = _sanitize(message.name)
    fdp = descriptor_pb2.FileDescriptorProto(name=f"{pkg.replace('.', '/')}/{name}.proto",
                                             package=pkg, syntax="proto2")
    msg = fdp.message_type.add(name=name)
    fields = []
    for i, sig in enumerate(message.signals):
        msg.field.add(name=_sanitize(sig.name), number=i + 1,
                      type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
                      label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
        fields.append(sig.name)
    data = descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()
    return DecodedSchema(f"{pkg}.{name}", data, fields)


def _layout(fields: tuple[int, ...]) -> np.dtype:
    """Packed record of (tag, float64) pairs for the given field indices."""
    spec = []
    for i in fields:
        spec.append((f"t{i}", "u1", (len(_tag(i + 1)),)))
        spec.append((f"v{i}", "<f8"))
    return np.dtype(spec)


def encode_pages(schema: DecodedSchema, decoded: DecodedMessage):
    """Yield (row indices, payload rows (n, L) uint8) per group of frames sharing a layout."""
    n = decoded.timestamp_ns.size
    k = len(schema.fields)
    partial = [j for j, name in enumerate(schema.fields) if decoded.present[name] is not None]
    if not partial:
        groups = [(np.arange(n), tuple(range(k)))]
    else:  # multiplexed or short frames: one group per combination of present signals
        code = np.zeros(n, np.int64)
        for bit, j in enumerate(partial):
            code |= decoded.present[schema.fields[j]].astype(np.int64) << bit
        keys, inverse = np.unique(code, return_inverse=True)
        groups = []
        for g, key in enumerate(keys.tolist()):
            absent = {j for bit, j in enumerate(partial) if not (key >> bit) & 1}
            groups.append((np.flatnonzero(inverse == g),
                           tuple(j for j in range(k) if j not in absent)))
    for rows, fields in groups:
        dtype = _layout(fields)
        out = np.empty(rows.size, dtype)
        for i in fields:
            out[f"t{i}"] = np.frombuffer(_tag(i + 1), np.uint8)
            values = decoded.values[schema.fields[i]]  # integers become doubles here
            out[f"v{i}"] = values if rows.size == n else values[rows]
        yield rows, out.view(np.uint8).reshape(rows.size, dtype.itemsize)
