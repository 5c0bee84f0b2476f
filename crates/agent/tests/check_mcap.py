#!/usr/bin/env python3
"""Check a PanoNav episode log with the official Python MCAP reader.

Reads the file twice: front to back (CRCs checked, Header first, Footer last) and through its
index. Decodes EVERY message (Protobuf with mcap_protobuf's decoder, built from the descriptors stored
in the file; JSON with json.loads, then validated against the JSON Schema its channel declares,
with the `jsonschema` package's validator for the schema's draft, the schema itself checked
against its metaschema first), checks schema names and encodings, compares the summary's
message count, prints the count per topic, and exits non-zero on any failure.

    pip install mcap mcap-protobuf-support jsonschema
    python crates/agent/tests/check_mcap.py FILE [--expect /topic=COUNT ...]
"""

import argparse
import collections
import json
import sys

try:
    from mcap.reader import make_reader
    from mcap.records import Footer, Header, Message
    from mcap.stream_reader import StreamReader
    from mcap_protobuf.decoder import DecoderFactory
    import jsonschema
except ImportError as e:  # pragma: no cover - environment problem, not a log problem
    sys.exit(f"{e}: run `pip install mcap mcap-protobuf-support jsonschema`")

PROTOBUF_SCHEMAS = {
    "foxglove.CompressedImage",
    "foxglove.FrameTransform",
    "foxglove.PoseInFrame",
    "foxglove.PosesInFrame",
    "foxglove.CameraCalibration",
    "foxglove.Log",
    "foxglove.Pose",
    "foxglove.Vector3",
    "foxglove.Quaternion",
    "google.protobuf.Timestamp",
}


def linear_pass(path):
    """Reads every record front to back, checking CRCs: (failures, messages seen)."""
    failures = []
    with open(path, "rb") as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    if not records or not isinstance(records[0], Header):
        failures.append("the first record is not a Header")
    if not records or not isinstance(records[-1], Footer):
        failures.append("the last record is not a Footer: the log was not finished")
    return failures, sum(isinstance(r, Message) for r in records)


def check(path, expect):
    failures, linear_messages = linear_pass(path)
    counts = collections.Counter()
    schemas = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            failures.append("no summary section: the log was not finished")
        factory = DecoderFactory()
        decoders = {}
        validators = {}
        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            counts[topic] += 1
            where = f"{topic} #{counts[topic]}"
            if schema is None:
                failures.append(f"{where}: channel has no schema")
                continue
            schemas[topic] = (schema.name, schema.encoding, channel.message_encoding)
            try:
                if channel.message_encoding == "protobuf":
                    if schema.encoding != "protobuf":
                        raise ValueError(f"schema encoding {schema.encoding!r}, want 'protobuf'")
                    if schema.name not in PROTOBUF_SCHEMAS:
                        raise ValueError(f"unexpected Protobuf schema {schema.name!r}")
                    dec = decoders.get(schema.id)
                    if dec is None:
                        dec = factory.decoder_for(channel.message_encoding, schema)
                        if dec is None:
                            raise ValueError("mcap_protobuf has no decoder for it")
                        decoders[schema.id] = dec
                    obj = dec(message.data)
                    if obj.DESCRIPTOR.full_name != schema.name:
                        raise ValueError(f"decoded as {obj.DESCRIPTOR.full_name}")
                    if obj.ByteSize() != len(message.data):
                        raise ValueError(
                            f"re-encodes to {obj.ByteSize()} bytes, stored {len(message.data)}: "
                            "unknown fields?")
                    if hasattr(obj, "timestamp") and not obj.HasField("timestamp"):
                        raise ValueError("no timestamp")
                elif channel.message_encoding == "json":
                    if schema.encoding != "jsonschema":
                        raise ValueError(f"schema encoding {schema.encoding!r}, want 'jsonschema'")
                    if not schema.name:
                        raise ValueError("empty schema name")
                    validator = validators.get(schema.id)
                    if validator is None:
                        declared = json.loads(schema.data)
                        if not isinstance(declared, dict):
                            raise ValueError("the JSON Schema is not an object")
                        cls = jsonschema.validators.validator_for(declared)
                        cls.check_schema(declared)
                        validator = validators[schema.id] = cls(declared)
                    record = json.loads(message.data)
                    errors = sorted(validator.iter_errors(record), key=lambda e: list(e.path))
                    if errors:
                        raise ValueError("; ".join(
                            f"at /{'/'.join(map(str, e.path))}: {e.message[:300]}"
                            for e in errors[:3]))
                else:
                    raise ValueError(f"unexpected message encoding {channel.message_encoding!r}")
            except Exception as e:  # noqa: BLE001 - every failure is reported, none hidden
                failures.append(f"{where} ({schema.name}): {type(e).__name__}: {e}")
        if summary is not None and summary.statistics is not None:
            total = sum(counts.values())
            if summary.statistics.message_count != total:
                failures.append(
                    f"summary counts {summary.statistics.message_count} messages, read {total}")
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    if linear_messages != sum(counts.values()):
        failures.append(
            f"a linear read finds {linear_messages} messages, the indexed read {sum(counts.values())}")

    for topic in sorted(counts):
        name, enc, msg_enc = schemas.get(topic, ("?", "?", "?"))
        print(f"{counts[topic]:6d}  {topic}  [{name}, {enc}/{msg_enc}]")
    for name, md in sorted(metadata.items()):
        print(f"metadata {name}: {md}")
    for item in expect:
        topic, sep, want = item.rpartition("=")
        if not sep or not want.isdigit():
            failures.append(f"--expect {item!r}: write TOPIC=COUNT")
        elif counts.get(topic, 0) != int(want):
            failures.append(f"{topic}: {counts.get(topic, 0)} messages, expected {want}")
    return failures, counts


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--expect", action="append", default=[], metavar="TOPIC=COUNT")
    args = ap.parse_args()
    try:
        failures, counts = check(args.file, args.expect)
    except Exception as e:  # noqa: BLE001 - an unreadable file is a failure too
        print(f"FAIL: cannot read {args.file}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    for f in failures:
        print(f"FAIL: {f}", file=sys.stderr)
    total = sum(counts.values())
    if failures:
        print(f"{len(failures)} failures in {args.file} ({total} messages)", file=sys.stderr)
        return 1
    print(f"OK: {total} messages in {len(counts)} topics decoded")
    return 0


if __name__ == "__main__":
    sys.exit(main())
