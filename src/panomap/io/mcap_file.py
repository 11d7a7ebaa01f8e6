"""Standalone MCAP files of ROS 2 (CDR) messages, read with ``mcap`` + ``mcap-ros2-support``.

The file's summary section (written at the end) indexes the chunks, so a scan is read by seeking
to its chunk. A file without a readable summary was cut off while recording: it is refused as
truncated rather than scanned from the start, since its last chunk may be half-written too.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from panomap.errors import DataError
from panomap.io.extras import require


class McapSource:
    """The topics and decoded messages of one ``.mcap`` file."""

    def __init__(self, path: Path) -> None:
        require("mcap_ros2", "ros", "reading MCAP files")
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        self.path = Path(path)
        self._file = open(self.path, "rb")  # noqa: SIM115 - held open for lazy reads, see close()
        try:
            # Chunk CRCs checked on read: a damaged chunk is named as such, not decoded to garbage.
            self.reader = make_reader(self._file, validate_crcs=True,
                                      decoder_factories=[DecoderFactory()])
            self.reader.get_header()
            summary = self.reader.get_summary()
        except Exception as err:  # mcap raises McapError subclasses, struct.error and EOFError
            self._file.close()
            raise DataError(f"{self.path}: is not a readable MCAP file; it is truncated or "
                            f"damaged ({type(err).__name__}: {err}).") from None
        if summary is None or summary.statistics is None:
            self._file.close()
            raise DataError(f"{self.path}: has no summary section, so it is truncated (cut off "
                            "while recording) or was written without one.")
        counts = summary.statistics.channel_message_counts
        self._topics = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            msgtype = schema.name if schema is not None else "unknown"
            old = self._topics.get(ch.topic, (msgtype, 0))
            self._topics[ch.topic] = (msgtype, old[1] + counts.get(cid, 0))
        self._encodings = {ch.message_encoding for ch in summary.channels.values()}

    def topics(self) -> dict[str, tuple[str, int]]:
        return dict(self._topics)

    def messages(self, topics: list[str], start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[tuple[str, int, object]]:
        if not any(t in self._topics for t in topics):
            return
        try:
            for _, channel, message, decoded in self.reader.iter_decoded_messages(
                    topics=topics, starting_at=start_ns, ending_before=stop_ns):
                yield channel.topic, message.log_time, decoded
        except DataError:
            raise
        except Exception as err:
            raise DataError(f"{self.path}: a message could not be read; the file is truncated "
                            f"or damaged, or not ROS 2 CDR ({type(err).__name__}: {err})."
                            ) from None

    def close(self) -> None:
        self._file.close()
