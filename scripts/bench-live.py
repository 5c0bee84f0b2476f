#!/usr/bin/env python3
"""The live view under hostile and healthy viewers, measured on a panonav binary.

Each case runs `panonav run --target sofa --seed 2 --live 127.0.0.1:PORT --live-wait 3 --json`
(the bundled episode; `nolive` without `--live`, `alone` with it and no viewer) with the
case's clients, all on 127.0.0.1, and prints one row: the
episode's wall time (its own `wall_seconds`), the time it spent publishing (the live summary's
"(X ms)"), the process's peak RSS (`/usr/bin/time`), the time from the episode's end to the
process's exit, what the healthy viewer (Foxglove's npm client, when the case has one) received
and the close code it saw, and whether the episode's result equals the one without viewers.

Usage: scripts/bench-live.py [--bin target/debug/panonav] [--runs 3] [--cases a,b,...]
The npm client comes from target/node-viewer (scripts/install-deps.sh --test installs it).
Every client here is bounded in count and time and talks to 127.0.0.1 only.
"""
import argparse
import base64
import json
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
UPGRADE = (
    "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
    "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n"
)


def frame(opcode, payload, fin=True):
    """A masked client frame (mask key 0)."""
    n = len(payload)
    h = bytes([(0x80 if fin else 0) | opcode])
    if n < 126:
        h += bytes([0x80 | n])
    elif n <= 0xFFFF:
        h += bytes([0x80 | 126]) + n.to_bytes(2, "big")
    else:
        h += bytes([0x80 | 127]) + n.to_bytes(8, "big")
    return h + b"\0\0\0\0" + payload


class RawClient:
    """A minimal WebSocket client: handshake, read text frames, send frames."""

    def __init__(self, port, timeout=10):
        self.s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
        self.s.sendall(UPGRADE.encode())
        head = b""
        while b"\r\n\r\n" not in head:
            c = self.s.recv(1)
            if not c:
                raise ConnectionError("closed during the handshake")
            head += c
        self.ok = head.startswith(b"HTTP/1.1 101")
        self.head = head.decode(errors="replace")
        self.buf = b""

    def _read(self, n):
        while len(self.buf) < n:
            c = self.s.recv(65536)
            if not c:
                raise ConnectionError("closed")
            self.buf += c
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def read_frame(self):
        h = self._read(2)
        n = h[1] & 0x7F
        if n == 126:
            n = int.from_bytes(self._read(2), "big")
        elif n == 127:
            n = int.from_bytes(self._read(8), "big")
        return h[0] & 0x0F, self._read(n)

    def channels(self, want=20, within=10.0):
        """Reads serverInfo/advertise until `want` channels are known."""
        ids = []
        t0 = time.time()
        self.s.settimeout(0.5)
        while len(ids) < want and time.time() - t0 < within:
            try:
                op, payload = self.read_frame()
            except socket.timeout:
                continue
            if op == 1:
                m = json.loads(payload)
                if m.get("op") == "advertise":
                    ids += [c["id"] for c in m["channels"]]
        return ids

    def subscribe(self, ids):
        subs = [{"id": i, "channelId": c} for i, c in enumerate(ids)]
        self.s.sendall(frame(1, json.dumps({"op": "subscribe", "subscriptions": subs}).encode()))


def start(binary, extra=()):
    log = tempfile.NamedTemporaryFile(suffix=".err", delete=False)
    cmd = ["/usr/bin/time", "-f", "MAXRSS_KB %M", binary, "run", "--target", "sofa", "--seed",
           "2", "--quiet", "--json", "--live", "127.0.0.1:0", *(extra or ["--live-wait", "3"])]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, cwd=ROOT)
    p.err_path = log.name
    t0 = time.time()
    while time.time() - t0 < 60:
        m = re.search(r"live     ws://127\.0\.0\.1:(\d+)", open(log.name).read())
        if m:
            return p, int(m.group(1))
        time.sleep(0.02)
    p.kill()
    raise RuntimeError("no live address: " + open(log.name).read())


def finish(p, t_start, out_of=None):
    out, _ = p.communicate(timeout=300)
    t_exit = time.time()
    err = open(p.err_path).read()
    os.unlink(p.err_path)
    report = json.loads(out)
    publish = re.search(r"messages published \(([\d.]+) ms\)", err)
    rss = re.search(r"MAXRSS_KB (\d+)", err)
    return {
        "report": report,
        "wall": report["wall_seconds"],
        "publish_ms": float(publish.group(1)) if publish else None,
        "rss_mib": int(rss.group(1)) / 1024 if rss else None,
        # the episode started when the clients were in place (t_start); it ran `wall` seconds
        "exit_after_end": t_exit - t_start - report["wall_seconds"],
        "stderr": err,
    }


def npm_viewer(port, timeout=90):
    env = dict(os.environ, NODE_PATH=os.path.join(ROOT, "target/node-viewer/node_modules"))
    return subprocess.Popen(["node", os.path.join(ROOT, "tests/foxglove_ws_client.js"),
                             f"127.0.0.1:{port}", str(timeout)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)


def viewer_result(v):
    """The npm viewer's JSON report, once it has exited (None if it printed nothing)."""
    out, _ = v.communicate(timeout=120)
    return json.loads(out) if out else None


def case_nolive(binary):
    t = time.time()
    cmd = ["/usr/bin/time", "-f", "MAXRSS_KB %M", binary, "run", "--target", "sofa", "--seed",
           "2", "--quiet", "--json"]
    log = tempfile.NamedTemporaryFile(suffix=".err", delete=False)
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, cwd=ROOT)
    p.err_path = log.name
    r = finish(p, t)
    r["exit_after_end"] = None
    return r, None


def case_alone(binary):
    p, port = start(binary, ["--live-wait", "0"])
    return finish(p, time.time()), None


def case_healthy(binary):
    p, port = start(binary)
    v = npm_viewer(port)
    t = time.time()
    r = finish(p, t)
    out, err = v.communicate(timeout=120)
    return r, json.loads(out) if out else {"errors": [err.decode()]}


def case_slowloris(binary):
    p, port = start(binary)
    s = socket.create_connection(("127.0.0.1", port))
    stop = threading.Event()

    def drip():
        # one byte every 4 s, for at most 60 s (then the connection is closed): a server that
        # waits for the handshake's end cannot exit before that
        t0 = time.time()
        for b in UPGRADE.encode():
            if stop.wait(4.0) or time.time() - t0 > 60:
                break
            try:
                s.send(bytes([b]))
            except OSError:
                break
        s.close()

    th = threading.Thread(target=drip, daemon=True)
    th.start()
    v = npm_viewer(port)  # the --live-wait ends when a viewer is connected
    t = time.time()
    r = finish(p, t)
    stop.set()
    return r, viewer_result(v)


def case_oversize(binary):
    p, port = start(binary)
    v = npm_viewer(port)
    time.sleep(0.3)
    subs = ",".join(f'{{"id":{i},"channelId":{1 + i % 20}}}' for i in range(600_000))
    big = f'{{"op":"subscribe","subscriptions":[{subs}]}}'.encode()
    senders = []
    t = time.time()
    for _ in range(8):
        c = RawClient(port)

        def send(c=c):
            try:
                c.s.sendall(frame(1, big))
            except OSError:
                pass

        th = threading.Thread(target=send, daemon=True)
        th.start()
        senders.append(th)
    r = finish(p, t)
    return r, viewer_result(v)


def case_fragments(binary):
    p, port = start(binary)
    v = npm_viewer(port)
    time.sleep(0.3)
    chunk = b"a" * (1 << 20)
    t = time.time()

    def flood():
        try:
            c = RawClient(port, timeout=30)
            for i in range(63):
                c.s.sendall(frame(1 if i == 0 else 0, chunk, fin=(i == 62)))
        except OSError:
            pass

    ths = [threading.Thread(target=flood, daemon=True) for _ in range(20)]
    for th in ths:
        th.start()
    r = finish(p, t)
    return r, viewer_result(v)


def case_stalled100(binary):
    p, port = start(binary)
    clients = []
    for _ in range(100):
        try:
            c = RawClient(port, timeout=5)
            if c.ok:
                clients.append(c)
        except OSError:
            pass
    # the first viewer ended --live-wait; channels appear once the episode publishes
    t = time.time()
    for c in clients:
        try:
            c.subscribe(c.channels(want=20, within=5.0))
        except OSError:
            pass
    r = finish(p, t)
    r["accepted"] = len(clients)
    return r, None


def case_http(binary):
    p, port = start(binary, ["--live-wait", "0"])
    answers = {}
    for name, data in [("plain GET", b"GET / HTTP/1.1\r\nHost: x\r\n\r\n"),
                       ("garbage", b"\x16\x03\x01\x00\xa5\x01\x00\x00")]:
        s = socket.create_connection(("127.0.0.1", port), timeout=10)
        s.sendall(data)
        got = b""
        try:
            while True:
                c = s.recv(4096)
                if not c:
                    break
                got += c
        except OSError:
            pass
        answers[name] = got.split(b"\r\n", 1)[0].decode(errors="replace") or "(connection dropped, no answer)"
    r = finish(p, time.time())
    r["answers"] = answers
    return r, None


CASES = {
    "nolive": case_nolive,
    "alone": case_alone,
    "healthy": case_healthy,
    "slowloris": case_slowloris,
    "oversize": case_oversize,
    "fragments": case_fragments,
    "stalled100": case_stalled100,
    "http": case_http,
}


def strip(report):
    return {k: v for k, v in report.items() if k not in ("wall_seconds", "model_seconds")}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target/debug/panonav"))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--cases", default=",".join(CASES))
    a = ap.parse_args()
    os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.mkdtemp())
    os.chmod(os.environ["XDG_RUNTIME_DIR"], 0o700)
    reference = None
    for name in a.cases.split(","):
        rows = []
        for _ in range(a.runs):
            r, viewer = CASES[name](a.bin)
            if reference is None:
                reference = strip(r["report"])
            same = strip(r["report"]) == reference
            v = ""
            if viewer:
                got = sum(viewer.get("received", {}).values())
                images = sum(n for t, n in viewer.get("received", {}).items() if t.endswith("/image") or "dots" in t)
                v = f"viewer got {got} msgs ({images} images), close {(viewer.get('close') or {}).get('code')}"
            extra = r.get("answers") or (f"{r['accepted']} of 100 accepted" if "accepted" in r else "")
            rows.append((r["wall"], r["publish_ms"], r["rss_mib"], r["exit_after_end"], same, v, extra))
        def rng(i, fmt):
            vals = [row[i] for row in rows if row[i] is not None]
            return f"{fmt.format(min(vals))}-{fmt.format(max(vals))}" if vals else "-"
        print(f"| {name} | {rng(0, '{:.2f}')} s | {rng(1, '{:.1f}')} ms | {rng(2, '{:.0f}')} MiB | "
              f"{rng(3, '{:.1f}')} s | {'same' if all(r[4] for r in rows) else 'DIFFERENT'} | "
              f"{'; '.join(sorted(set(r[5] for r in rows)))} | {rows[0][6]} |", flush=True)


if __name__ == "__main__":
    main()
