#!/usr/bin/env python3
"""Compare the Foxglove Protobuf schemas stored in a PanoNav episode log with the upstream ones.

PanoNav writes the descriptors of the Foxglove message types it logs (`foxglove.*`, built in
code in crates/agent/src/mcap_log/descriptors.rs). This reads each Protobuf schema of the file,
and compares every message type in it that upstream defines (the type and the ones it nests)
with the descriptor of Foxglove's own `foxglove-schemas-protobuf` package (PyPI): field names,
numbers, types, labels and message/enum type names, and enum values. Exits non-zero naming
every difference.

    pip install mcap foxglove-schemas-protobuf
    python crates/agent/tests/check_foxglove_schemas.py FILE
"""

import importlib
import sys

try:
    from google.protobuf import descriptor_pb2
    from mcap.reader import make_reader
except ImportError as e:  # pragma: no cover - environment problem, not a log problem
    sys.exit(f"{e}: run `pip install mcap foxglove-schemas-protobuf`")


def upstream_file(type_name):
    """The upstream FileDescriptorProto of `foxglove.X` (None for types upstream lacks)."""
    package, _, name = type_name.rpartition(".")
    if package != "foxglove":
        return None
    try:
        module = importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2")
    except ImportError:
        return None
    proto = descriptor_pb2.FileDescriptorProto()
    getattr(module, name).DESCRIPTOR.file.CopyToProto(proto)
    return proto


def fields(msg):
    return {
        f.name: (f.number, f.type, f.label, f.type_name.lstrip("."))
        for f in msg.field
    }


def compare_message(full_name, ours, theirs, problems):
    a, b = fields(ours), fields(theirs)
    for name in sorted(set(a) | set(b)):
        if name not in a:
            problems.append(f"{full_name}: field {name} is missing (upstream {b[name]})")
        elif name not in b:
            problems.append(f"{full_name}: field {name} is not upstream's")
        elif a[name] != b[name]:
            problems.append(
                f"{full_name}.{name}: (number, type, label, type) {a[name]} vs upstream {b[name]}"
            )
    ours_enums = {e.name: e for e in ours.enum_type}
    for e in theirs.enum_type:
        mine = ours_enums.get(e.name)
        values = {v.name: v.number for v in e.value}
        if mine is None:
            if any(f.type_name.lstrip(".").endswith(e.name) for f in ours.field):
                problems.append(f"{full_name}: enum {e.name} is missing")
        elif {v.name: v.number for v in mine.value} != values:
            problems.append(f"{full_name}.{e.name}: values differ from upstream {values}")


def messages(file_set):
    """Every message type of a FileDescriptorSet by full name."""
    out = {}
    for f in file_set.file:
        for m in f.message_type:
            out[f"{f.package}.{m.name}" if f.package else m.name] = m
    return out


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    problems, checked = [], set()
    with open(sys.argv[1], "rb") as fh:
        schemas = make_reader(fh).get_summary().schemas.values()
    for schema in schemas:
        if schema.encoding != "protobuf":
            continue
        file_set = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        for full_name, ours in messages(file_set).items():
            if full_name in checked:
                continue
            upstream = upstream_file(full_name)
            if upstream is None:
                continue
            theirs = {m.name: m for m in upstream.message_type}.get(full_name.rpartition(".")[2])
            if theirs is None:
                problems.append(f"{full_name}: not in upstream's {upstream.name}")
                continue
            compare_message(full_name, ours, theirs, problems)
            checked.add(full_name)
    if not checked:
        problems.append("no foxglove.* Protobuf schema in the file")
    for p in problems:
        print("MISMATCH", p, file=sys.stderr)
    if problems:
        sys.exit(1)
    print(f"OK: {len(checked)} Foxglove types match upstream: {', '.join(sorted(checked))}")


if __name__ == "__main__":
    main()
