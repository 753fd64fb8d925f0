"""A fake viser browser: connect, register with a camera message, decode message batches (viser 1.1)."""

from __future__ import annotations

import time
from typing import Any

import msgspec
import viser
import viser._messages as vm
import zstandard

PROTOCOL = f"viser-v{viser.__version__}"


def camera_message(width: int = 640, height: int = 480) -> bytes:
    """A viewer's camera report for a canvas of ``width`` × ``height`` pixels."""
    msg = vm.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0),
        position=(3.0, 3.0, 3.0),
        fov=1.0,
        near=0.01,
        far=100.0,
        image_height=height,
        image_width=width,
        look_at=(0.0, 0.0, 0.0),
        up_direction=(0.0, 0.0, 1.0),
    )
    return msgspec.msgpack.encode(msg.as_serializable_dict())


def decode_batch(frame: bytes) -> dict[str, Any]:
    """The msgpack map of one viser websocket frame (messages, timestampSec, binaryBufferLengths)."""
    n_in, n_c = int.from_bytes(frame[0:8], "little"), int.from_bytes(frame[8:16], "little")
    return msgspec.msgpack.decode(zstandard.ZstdDecompressor().decompress(frame[16 : 16 + n_c], max_output_size=n_in))


def decode(frame: bytes) -> list[dict[str, Any]]:
    """Messages of one viser websocket frame."""
    return list(decode_batch(frame)["messages"])


def _buffers(data: bytes, lengths: list[int], start: int) -> list[bytes]:
    """The binary buffers viser appends after offset ``start``, each aligned to 8 bytes."""
    out, at = [], start
    for n in lengths:
        at += (8 - at % 8) % 8
        out.append(data[at : at + n])
        at += n
    return out


def resolve(value: Any, buffers: list[bytes]) -> Any:
    """``value`` with viser's binary placeholders (``{"__binary_index": i, "dtype": …}``) replaced by (dtype, bytes)."""
    if isinstance(value, dict):
        if "__binary_index" in value:
            return value["dtype"], buffers[value["__binary_index"]]
        return {k: resolve(v, buffers) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [resolve(v, buffers) for v in value]
    return value


def decode_recording(data: bytes) -> list[dict[str, Any]]:
    """The messages of a viser scene recording (``StateSerializer.serialize()``), their arrays resolved."""
    inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=int.from_bytes(data[:8], "little"))
    n = int.from_bytes(inner[:8], "little")
    payload = msgspec.msgpack.decode(inner[8 : 8 + n])
    buffers = _buffers(inner, payload["binaryBufferLengths"], 8 + n)
    return [resolve(message, buffers) for _, message in payload["messages"]]


def encode_batch(messages: list[dict[str, Any]], timestamp: float, buffers: list[bytes] = ()) -> bytes:
    """A frame as viser 1.1's message producer builds it (its own function aligns the binary buffers)."""
    from viser.infra._infra import _append_aligned_buffers

    inner = msgspec.msgpack.encode(
        {"messages": messages, "timestampSec": timestamp, "binaryBufferLengths": tuple(len(b) for b in buffers)}
    )
    packed = zstandard.ZstdCompressor(level=1).compress(inner)
    parts: list = [len(inner).to_bytes(8, "little"), len(packed).to_bytes(8, "little"), packed]
    _append_aligned_buffers(parts, [memoryview(b) for b in buffers], 16 + len(packed))
    return b"".join(parts)


def collect(ws: Any, seconds: float) -> list[dict[str, Any]]:
    """Decode everything a (sync) websocket receives for ``seconds``."""
    out: list[dict[str, Any]] = []
    deadline = time.monotonic() + seconds
    while (left := deadline - time.monotonic()) > 0:
        try:
            frame = ws.recv(timeout=left)
        except TimeoutError:
            break
        if isinstance(frame, bytes):
            out.extend(decode(frame))
    return out
