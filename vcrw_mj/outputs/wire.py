"""The protocol-buffer wire format, as little of it as the logs need by hand.

The logs' own sample blocks (mcap_log: vcrw.SampleBlock) are protobuf messages, so
that Foxglove and any MCAP tool decode them from the schema stored in the file; the
schema is a FileDescriptorSet built here from a list of fields, and the messages are
written and read field by field (varints, 64-bit and length-delimited fields: the
three wire types these messages use). No protobuf package is needed.
"""
from __future__ import annotations

import struct

#: Field types (FieldDescriptorProto.Type) used by the logs' messages.
DOUBLE, UINT32, STRING, BYTES = 1, 13, 9, 12
_WIRE = {DOUBLE: 1, UINT32: 0, STRING: 2, BYTES: 2}
_F64 = struct.Struct("<d")


class WireError(ValueError):
    """Bytes that are not a well-formed protobuf message."""


def varint(n: int) -> bytes:
    out = bytearray()
    while n > 0x7F:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def _key(number: int, wire: int) -> bytes:
    return varint(number << 3 | wire)


def field(number: int, kind: int, value) -> bytes:
    """One field of a message: a number, a str or bytes according to ``kind``."""
    if kind == DOUBLE:
        return _key(number, 1) + _F64.pack(value)
    if kind == UINT32:
        return _key(number, 0) + varint(int(value))
    data = value.encode() if isinstance(value, str) else bytes(value)
    return length_prefix(number, len(data)) + data


def length_prefix(number: int, size: int) -> bytes:
    """The key and length of a length-delimited field of ``size`` bytes (its content
    follows)."""
    return _key(number, 2) + varint(size)


def message(fields: list[tuple[int, int, object]]) -> bytes:
    """A message from (number, kind, value) triples, written in the order given."""
    return b"".join(field(n, k, v) for n, k, v in fields)


def _read_varint(buf, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        if i >= len(buf) or shift > 63:
            raise WireError("truncated or overlong varint")
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def read(buf, kinds: dict[int, int]) -> dict[int, object]:
    """The fields of a message whose numbers are in ``kinds`` (number -> kind), as
    numbers (DOUBLE, UINT32), str (STRING) or memoryview (BYTES); others are skipped."""
    view = memoryview(buf)
    out: dict[int, object] = {}
    i = 0
    while i < len(view):
        key, i = _read_varint(view, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _read_varint(view, i)
        elif wire == 1:
            if i + 8 > len(view):
                raise WireError("truncated 64-bit field")
            value, i = _F64.unpack_from(view, i)[0], i + 8
        elif wire == 2:
            n, i = _read_varint(view, i)
            if i + n > len(view):
                raise WireError("truncated length-delimited field")
            value, i = view[i:i + n], i + n
        elif wire == 5:
            value, i = None, i + 4
        else:
            raise WireError(f"unknown wire type {wire}")
        kind = kinds.get(number)
        if kind is None:
            continue
        if _WIRE[kind] != wire:
            raise WireError(f"field {number} has wire type {wire}, expected {_WIRE[kind]}")
        out[number] = bytes(value).decode() if kind == STRING else value
    return out


def file_descriptor_set(package: str, name: str,
                        fields: list[tuple[str, int, int]]) -> bytes:
    """A FileDescriptorSet holding one proto3 message ``package.name`` with ``fields``
    as (field name, number, kind): the schema data of an MCAP protobuf channel."""
    def field_proto(fname: str, number: int, kind: int) -> bytes:
        # FieldDescriptorProto: name 1, number 3, label 4 (1: optional), type 5,
        # json_name 10
        return message([(1, STRING, fname), (3, UINT32, number), (4, UINT32, 1),
                        (5, UINT32, kind), (10, STRING, fname)])
    desc = (field(1, STRING, name)                            # DescriptorProto.name
            + b"".join(field(2, BYTES, field_proto(*f)) for f in fields))
    file = message([(1, STRING, f"{package}/{name}.proto"), (2, STRING, package),
                    (4, BYTES, desc), (12, STRING, "proto3")])
    return field(1, BYTES, file)                               # FileDescriptorSet.file
