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

from acquisition.signal_decoder import DecodedMessage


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


def encode_pages(schema: DecodedSchema, decoded: DecodedMessage):
    """Yield (row indices, payload rows (n, L) uint8) per group of frames sharing a layout."""
    n = decoded.timestamp_ns.size
    presence = np.stack([decoded.present[s] for s in schema.fields], axis=1)  # (n, k)
    if presence.all():
        groups = [(np.arange(n), np.ones(len(schema.fields), bool))]
    else:
        keys, inverse = np.unique(presence, axis=0, return_inverse=True)
        groups = [(np.flatnonzero(inverse.ravel() == g), keys[g]) for g in range(len(keys))]
    for rows, mask in groups:
        fields = [i for i in range(len(schema.fields)) if mask[i]]
        tags = [_tag(i + 1) for i in fields]
        width = sum(len(t) + 8 for t in tags)
        out = np.empty((rows.size, width), np.uint8)
        pos = 0
        for i, tag in zip(fields, tags, strict=True):
            out[:, pos:pos + len(tag)] = np.frombuffer(tag, np.uint8)
            pos += len(tag)
            values = decoded.signals[schema.fields[i]][rows].astype("<f8")
            out[:, pos:pos + 8] = values.view(np.uint8).reshape(-1, 8)
            pos += 8
        yield rows, out
