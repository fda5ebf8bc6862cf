"""Rebuild a log whose writer died: ``recover(path) -> RecoverResult``.

A killed process leaves no summary and no footer, so indexed readers (Foxglove, ``mcap.reader``) refuse
the file. Every chunk written before the kill is intact: walk them (spgc_drone.log.scan) and write them
again, in the original order with the original times and sequence numbers, into a complete, indexed file.
The chunk that was being filled when the process died is lost (the recorder closes one every simulated
second, so about a second at most).

The output is marked: a metadata record ``spgc.recovered`` says what it was rebuilt from and whether that
file had been cut short (``was_complete`` false), so a report never takes a crashed run for a whole one.
Recovering a recovered file keeps the mark of the crash.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spgc_drone.log.container import FastMcapWriter
from spgc_drone.log.scan import PAYLOAD_OFFSET, LogFormatError, gather_u64, heads, open_file


@dataclass(frozen=True)
class RecoverResult:
    source: Path
    output: Path
    messages: int
    chunks: int
    channels: int
    was_complete: bool
    stopped: str  # where and why the source ended early ("" if it did not)
    bytes_unread: int  # bytes of the source after the last whole record

    def text(self) -> str:
        state = "was already complete" if self.was_complete else f"was truncated ({self.stopped})"
        return (
            f"{self.source} {state}; recovered {self.messages} messages on {self.channels} channels from "
            f"{self.chunks} chunks into {self.output}; {self.bytes_unread} trailing bytes could not be used"
        )


RECOVERED_METADATA = "spgc.recovered"
"""Name of the metadata record that marks a file written by ``recover`` (see the module docstring)."""


def _default_output(src: Path) -> Path:
    out = src.with_name(src.stem + ".recovered.mcap")
    k = 1
    while out.exists():
        out = src.with_name(f"{src.stem}.recovered-{k}.mcap")
        k += 1
    return out


def recover(path: str | Path, output: str | Path | None = None) -> RecoverResult:
    """Write the readable part of ``path`` to ``output`` (default ``<stem>.recovered.mcap``; never
    overwrites). Raises LogFormatError if ``path`` is not MCAP at all, or holds no message to save (then
    nothing is written)."""
    src = Path(path)
    result = open_file(src)
    if not result.message_count:
        why = result.stopped or "the log has no messages"
        raise LogFormatError(f"{src}: nothing to recover ({why}); no file written")
    out = Path(output) if output is not None else _default_output(src)
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    with open(out, "xb") as f:
        w = FastMcapWriter(f)
        w.start(library="spgc-drone recover")
        for sid in sorted(result.schemas):
            s = result.schemas[sid]
            schema_ids[sid] = w.register_schema(s.name, s.encoding, s.data)
        for cid in sorted(result.channels):
            c = result.channels[cid]
            channel_ids[cid] = w.register_channel(
                c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), dict(c.metadata)
            )
        crashed = not result.complete
        for m in result.metadata:
            if m.name == RECOVERED_METADATA:
                crashed = crashed or m.metadata.get("was_complete") != "true"
                continue
            w.add_metadata(m.name, dict(m.metadata))
        w.add_metadata(RECOVERED_METADATA, {"source": str(src), "was_complete": "false" if crashed else "true",
                                            "stopped": result.stopped})
        for a in result.attachments:
            w.add_attachment(a.name, a.media_type, a.data, a.log_time, a.create_time)
        written = 0
        for k in range(len(result.chunks)):
            raw = result.raw(k)
            ents = [e for e in result.entries(k, raw).values() if len(e)]
            if not ents:
                continue
            arr = np.frombuffer(raw, np.uint8)
            offset = np.sort(np.concatenate([e[:, 1] for e in ents]).astype(np.int64))
            head = heads(arr, offset)
            # original order: by time, then by the writer's sequence number, then by position
            order = np.lexsort((offset, head["sequence"], head["log_time"]))
            pub = gather_u64(arr, offset[order] + 23)
            for o, n, lt, pt, sq, c in zip(
                offset[order].tolist(),
                (head["len"][order].astype(np.int64) - 22).tolist(),
                head["log_time"][order].tolist(),
                pub.tolist(),
                head["sequence"][order].tolist(),
                head["channel"][order].tolist(),
                strict=True,
            ):
                new = channel_ids.get(c)
                if new is None:  # a message whose channel record was lost cannot be decoded: skip it
                    continue
                w.add_message(new, lt, raw[o + PAYLOAD_OFFSET : o + PAYLOAD_OFFSET + n], pt, sq)
                written += 1
        w.finish()
    return RecoverResult(
        source=src,
        output=out,
        messages=written,
        chunks=sum(1 for c in result.chunks if c.loose is None),
        channels=len(result.channels),
        was_complete=result.complete,
        stopped=result.stopped,
        bytes_unread=result.size - result.bytes_used,
    )
