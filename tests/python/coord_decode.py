#!/usr/bin/env python3
"""Decode a .tlog of coordination traffic with pymavlink, using the project's dialect XML.

usage: coord_decode.py DIALECT_XML TLOG WORKDIR

Generates the pymavlink module from DIALECT_XML (next to the common definitions pymavlink
ships), reads every record of TLOG (8-byte big-endian microseconds, then one frame), and
prints one JSON object: message counts by type, the decoded COORD_* messages of the typed
kinds, and the agent messages reassembled from the chunked kinds.
"""
import contextlib
import importlib.util
import json
import os
import shutil
import struct
import sys

from pymavlink.generator import mavgen

CHUNKED = {"COORD_TASK_VIEW", "COORD_SCHEDULE", "COORD_NONLOCAL_REQUEST", "COORD_AWARD", "COORD_REPLAN", "COORD_AGENT_JSON"}


def generate(xml, workdir):
    """Builds the Python module for xml in workdir and imports it."""
    import pymavlink

    defs = os.path.join(os.path.dirname(pymavlink.__file__), "dialects", "v20")
    for name in ("common.xml", "standard.xml", "minimal.xml"):
        shutil.copy(os.path.join(defs, name), workdir)
    shutil.copy(xml, workdir)
    out = os.path.join(workdir, "coordination.py")
    opts = mavgen.Opts(out, wire_protocol="2.0", language="Python3", validate=True)
    with contextlib.redirect_stdout(sys.stderr):  # mavgen reports progress on stdout
        ok = mavgen.mavgen(opts, [os.path.join(workdir, os.path.basename(xml))])
    if not ok:
        raise SystemExit("mavgen failed")
    spec = importlib.util.spec_from_file_location("coordination", out)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def frames(data):
    """Yields the frame of each tlog record."""
    at = 0
    while at + 8 < len(data):
        at += 8
        stx = data[at]
        if stx == 0xFD:
            length = 12 + data[at + 1] + (13 if data[at + 2] & 1 else 0)
        elif stx == 0xFE:
            length = 8 + data[at + 1]
        else:
            raise SystemExit("record at %d does not start a frame (0x%02x)" % (at, stx))
        yield data[at:at + length]
        at += length


def main():
    xml, tlog, workdir = sys.argv[1:4]
    module = generate(xml, workdir)
    mav = module.MAVLink(None)
    counts, typed, chunks = {}, [], {}
    with open(tlog, "rb") as f:
        data = f.read()
    for frame in frames(data):
        for m in mav.parse_buffer(frame) or []:
            kind = m.get_type()
            counts[kind] = counts.get(kind, 0) + 1
            if kind in CHUNKED:
                key = (m.get_srcSystem(), kind, m.transfer)
                chunks.setdefault(key, {})[m.chunk] = (m.chunk_count, bytes(m.data[:m.chunk_len]))
            elif kind.startswith("COORD_") and kind not in ("COORD_ACK", "COORD_HELLO"):
                d = m.to_dict()
                for k, v in d.items():
                    if isinstance(v, (bytes, bytearray)):
                        d[k] = v.decode("utf-8", "replace")
                typed.append(d)
    documents = []
    for (src, kind, transfer), parts in sorted(chunks.items()):
        count = next(iter(parts.values()))[0]
        if len(parts) == count:
            body = b"".join(parts[i][1] for i in range(count))
            documents.append({"src": src, "type": kind, "message": json.loads(body)})
    print(json.dumps({"counts": counts, "typed": typed, "documents": documents}))


if __name__ == "__main__":
    main()
