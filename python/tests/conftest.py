"""Shared helpers of the panonav Python tests: an MCAP reader on the official ``mcap``
package, the ``panonav`` binary for comparisons with the CLI, and the episode both the
scripted-callable and the log tests use."""

from __future__ import annotations

import collections
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any, Dict, List

import pytest

os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.mkdtemp(prefix="panonav-xdg-"))
os.chmod(os.environ["XDG_RUNTIME_DIR"], 0o700)

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python" / "examples"))

# The episode of the scripted-callable tests: the bundled house, the sofa, start seed 1 with
# the 360° rig (5 decisions, 78 steps, an approach; checked to succeed offline when chosen).
EPISODE = dict(target="sofa", seed=1, rig_360=True, max_steps=200)


class Log:
    """A finished MCAP episode log read with the official reader."""

    def __init__(self, path: Path) -> None:
        from mcap.reader import make_reader
        from mcap.records import Footer, Header
        from mcap.stream_reader import StreamReader

        with open(path, "rb") as f:
            records = list(StreamReader(f, validate_crcs=True).records)
        self.finished = bool(records) and isinstance(records[0], Header) and isinstance(
            records[-1], Footer
        )
        self.messages: Dict[str, List[Any]] = collections.defaultdict(list)
        self.metadata: Dict[str, Dict[str, str]] = {}
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            self.summary = reader.get_summary()
            for m in reader.iter_metadata():
                self.metadata[m.name] = dict(m.metadata)
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if channel.message_encoding == "json":
                    self.messages[channel.topic].append(json.loads(message.data))


def read_log(path: Path) -> Log:
    return Log(Path(path))


def compressed_images(path: Path) -> Dict[str, List[bytes]]:
    """The image bytes of every ``foxglove.CompressedImage`` topic, in log order."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out: Dict[str, List[bytes]] = collections.defaultdict(list)
    factory = DecoderFactory()
    decoders: Dict[int, Any] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema is None or schema.name != "foxglove.CompressedImage":
                continue
            if schema.id not in decoders:
                decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
            out[channel.topic].append(bytes(decoders[schema.id](message.data).data))
    return out


@pytest.fixture(scope="session")
def panonav_bin() -> str:
    """The panonav CLI (PANONAV_BIN, else target/release or target/debug)."""
    env = os.environ.get("PANONAV_BIN")
    for c in [env, REPO / "target" / "release" / "panonav", REPO / "target" / "debug" / "panonav"]:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return str(c)
    found = shutil.which("panonav")
    if found:
        return found
    pytest.skip("no panonav binary: run `cargo build` first or set PANONAV_BIN")
    raise AssertionError  # unreachable
