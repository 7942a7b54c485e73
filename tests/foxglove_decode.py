"""Decode Foxglove's protobuf well-known messages the way a viewer does: from the schema
(a FileDescriptorSet) that the MCAP file or the WebSocket advertisement carries."""

from __future__ import annotations

import base64

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


def message_class(schema_name: str, schema: bytes | str):
    """The protobuf class for ``schema_name`` (bytes, or base64 text as the WebSocket sends)."""
    data = base64.b64decode(schema) if isinstance(schema, str) else schema
    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(data).file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def yaw(q) -> float:
    import math

    return 2 * math.atan2(q.z, q.w)
