"""Live scan link (drivers.tcp_link) over loopback: wire format, servers in other processes, reconnection,
slow consumers. Every wait is bounded by a deadline; only 127.0.0.1 is used."""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import re
import select
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from drivers.carmen import CarmenReader
from drivers.log_source import LogRecord
from drivers.robot import SimulatedRobot
from drivers.scan import Scan
from drivers.tcp_link import (
    HEADER,
    HELLO,
    MAGIC,
    SCAN,
    SCAN_FIXED,
    SUBSCRIBE,
    LinkError,
    ProtocolMismatch,
    ScanClient,
    ScanServer,
    decode_scan,
    encode_frame,
    encode_scan,
    read_frame,
)
from drivers.world_files import bundled_world

HEAD = Path(__file__).parent / "data" / "intel_head.clf"
REPO = Path(__file__).resolve().parents[1]
HOST = "127.0.0.1"


def wait_until(cond, timeout: float, step: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(step)
    return bool(cond())


def same(a: LogRecord, b: LogRecord) -> bool:
    """Equal as sent: float32 ranges, everything else exact."""
    return (
        a.timestamp == b.timestamp
        and a.stamp_text == b.stamp_text
        and np.array_equal(a.odom_pose, b.odom_pose)
        and np.array_equal(a.scan.ranges.astype(np.float32).astype(float), b.scan.ranges)
        and (a.scan.angle_min, a.scan.angle_increment, a.scan.range_max)
        == (b.scan.angle_min, b.scan.angle_increment, b.scan.range_max)
    )


def receive(client: ScanClient, n: int, timeout: float) -> list[LogRecord]:
    out: list[LogRecord] = []
    deadline = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        rec = client.get(timeout=0.2)
        if rec is not None:
            out.append(rec)
        elif client.finished and len(client) == 0:
            break
    return out


# -- servers in other processes -------------------------------------------------------------------------


class CliServer:
    """``python -m drivers.tcp_link serve LOG`` in a subprocess; the port is read from its first line."""

    def __init__(self, log: Path, port: int = 0, rate: str = "none") -> None:
        cmd = [
            sys.executable,
            "-m",
            "drivers.tcp_link",
            "serve",
            str(log),
            "--port",
            str(port),
            "--rate",
            rate,
        ]
        self.proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready, _, _ = select.select([self.proc.stdout], [], [], 20.0)
        line = self.proc.stdout.readline() if ready else ""
        if not line.startswith("listening on"):
            self.kill()
            raise RuntimeError(f"server did not start: {line!r} {self.proc.stderr.read()[-2000:]}")
        self.port = int(line.rsplit(":", 1)[1])

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(10)
        for fh in (self.proc.stdout, self.proc.stderr):
            fh.close()


@pytest.fixture
def servers():
    started: list[CliServer] = []

    def start(*args, **kw) -> CliServer:
        s = CliServer(*args, **kw)
        started.append(s)
        return s

    yield start
    for s in started:
        s.kill()


def sim_readings(n: int, seed: int = 3) -> Iterator:
    """The simulator as a driver: a robot turning in place in the bundled 'house', one scan per step."""
    world = bundled_world("house")
    robot = SimulatedRobot(world, world.auto_start_pose(seed), seed=seed)
    for _ in range(n):
        yield robot.sense()[0]
        robot.turn(0.05)


def _sim_server(conn, n: int, seed: int) -> None:  # runs in a spawned process
    server = ScanServer(sim_readings(n, seed), HOST, 0, None, stream_id=f"sim-{seed}")
    conn.send(server.port)
    server.serve_forever()


# -- wire format ----------------------------------------------------------------------------------------


def make_record(k: int, n: int = 8, dt: float = 0.001) -> LogRecord:
    r = np.linspace(0.5, 4.0, n)
    r[k % n] = np.inf
    t = 10.0 + dt * k
    scan = Scan(r, -1.0, 2.0 / n, 5.0, t)
    return LogRecord(t, scan, np.array([k, -2.0 * k, 0.1]), f"{t:.6f}")


def test_frame_layout_and_round_trip():
    rec = make_record(3)
    frame = encode_scan(7, rec)
    magic, version, kind, length, _crc = HEADER.unpack_from(frame)
    assert (magic, version, kind) == (MAGIC, 1, SCAN) and magic == b"HMLS"
    assert length == len(frame) - 16 == 70 + len(rec.stamp_text) + 4 * 8
    assert struct.unpack_from("<Qd", frame, 16) == (7, rec.timestamp)  # little-endian seq, timestamp
    seq, back = decode_scan(frame[16:], "test")
    assert seq == 7 and same(rec, back) and np.isinf(back.scan.ranges[3])


def test_corrupt_frames_are_refused():
    import io

    frame = bytearray(encode_scan(1, make_record(1)))
    frame[-1] ^= 0xFF
    with pytest.raises(LinkError, match="CRC"):
        read_frame(io.BytesIO(bytes(frame)))
    with pytest.raises(ProtocolMismatch, match="bad magic"):
        read_frame(io.BytesIO(b"GET / HTTP/1.1\r\n\r\n"))
    with pytest.raises(LinkError, match="expected"):
        decode_scan(encode_frame(SCAN, b"\0" * 80)[16:])
    assert read_frame(io.BytesIO(b"")) is None


# -- streaming ------------------------------------------------------------------------------------------


def test_intel_from_another_process_in_order_and_exact(servers):
    expected = list(CarmenReader(HEAD))
    server = servers(HEAD)
    with ScanClient(HOST, server.port, maxlen=1000) as client:
        got = receive(client, len(expected) + 1, timeout=30)
        assert client.finished and client.get(timeout=0.0) is None
        assert client.hello["stream_id"].startswith("CarmenReader:")
    assert len(got) == len(expected) == 199
    assert all(same(a, b) for a, b in zip(expected, got, strict=True))
    assert client.dropped == client.duplicates == client.gaps == 0


def test_simulator_from_another_process():
    n = 250
    expected = list(sim_readings(n))
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_sim_server, args=(child, n, 3), daemon=True)
    proc.start()
    try:
        assert parent.poll(60), "simulator server did not start"
        port = parent.recv()
        with ScanClient(HOST, port, maxlen=1000) as client:
            got = receive(client, n + 1, timeout=60)
            assert client.finished
        assert len(got) == n
        for reading, rec in zip(expected, got, strict=True):
            assert rec.timestamp == reading.scan.timestamp
            np.testing.assert_array_equal(rec.odom_pose, reading.odom_pose)
            np.testing.assert_array_equal(rec.scan.ranges, reading.scan.ranges.astype(np.float32))
            assert rec.scan.n == 360 and rec.scan.range_max == reading.scan.range_max
    finally:
        proc.kill()
        proc.join(10)


def test_server_killed_and_restarted_client_continues(servers):
    expected = list(CarmenReader(HEAD))
    first = servers(HEAD, rate="20")  # ~2 s for the whole excerpt
    port = first.port
    got: list[LogRecord] = []
    with ScanClient(HOST, port, maxlen=1000, backoff=(0.05, 0.4)) as client:
        got += receive(client, 40, timeout=20)
        assert len(got) == 40
        first.kill()  # mid-stream: SIGKILL, no END
        assert wait_until(lambda: not client.connected, 5)
        assert not client.finished
        servers(HEAD, port=port, rate="20")  # same log, same port
        got += receive(client, len(expected) + 1, timeout=30)
        assert client.finished and client.reconnects >= 1
        assert client.duplicates == 0 and client.gaps == 0
    assert len(got) == len(expected)
    assert all(same(a, b) for a, b in zip(expected, got, strict=True))


def test_slow_consumer_does_not_block_server(servers):
    expected = list(CarmenReader(HEAD))
    server = servers(HEAD)
    t0 = time.monotonic()
    with ScanClient(HOST, server.port, maxlen=10) as client:
        assert wait_until(lambda: client.finished, 30), "the server did not finish streaming"
        elapsed = time.monotonic() - t0
        assert client.received == 199 and client.dropped == 189 and len(client) == 10
        tail = list(client.records(idle_timeout=1.0))
    assert [r.stamp_text for r in tail] == [r.stamp_text for r in expected[-10:]]
    assert elapsed < 30


def test_stalled_peer_loses_frames_not_the_others():
    """A peer that never reads fills its own bounded queue; the healthy client gets every record."""
    n = 1000
    # 2 ms apart (2 s at the recorded rate), 16 kB frames: 16 MB, more than the socket buffers (4 MB on
    # Linux loopback) and the stalled peer's queue (512 frames, 8 MB) hold; 1 s of slack for the healthy one
    records = [make_record(k, n=4000, dt=0.002) for k in range(n)]
    subscribe = encode_frame(SUBSCRIBE, b'{"stream_id": null, "resume_after": -1}')
    with (
        ScanServer(records, HOST, 0, "recorded", queue_size=512, stream_id="synthetic") as server,
        ScanClient(HOST, server.port, maxlen=n + 10) as client,
        socket.socket() as stalled,
    ):
        assert wait_until(lambda: client.connected, 5)  # the stream starts with the first subscriber
        stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stalled.connect((HOST, server.port))
        stalled.sendall(subscribe)  # and then never reads
        got = receive(client, n + 1, timeout=30)
        assert client.finished
        assert len(got) == n, (client.reconnects, client.gaps, client.error)
        assert all(same(a, b) for a, b in zip(records, got, strict=True))
        assert wait_until(lambda: server.finished, 5) and server.produced == n
        assert server.dropped > 0  # the stalled peer's oldest frames (the healthy one has left after END)


def test_get_never_blocks_longer_than_asked():
    probe = socket.socket()
    probe.bind((HOST, 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there
    client = ScanClient(HOST, port, backoff=(0.02, 0.1))
    try:
        t0 = time.monotonic()
        assert client.get(timeout=0.3) is None
        assert 0.25 <= time.monotonic() - t0 < 1.0
        t0 = time.monotonic()
        assert client.get(timeout=0) is None and time.monotonic() - t0 < 0.1
        assert isinstance(client.error, OSError) and not client.connected
    finally:
        t0 = time.monotonic()
        client.close()
        assert time.monotonic() - t0 < 1.0


def test_recorded_rate_paces_the_stream():
    records = [make_record(k) for k in range(11)]
    records = [LogRecord(r.timestamp * 50 - 500, r.scan, r.odom_pose) for r in records]  # 50 ms apart
    with ScanServer(records, HOST, 0, 2.0) as server, ScanClient(HOST, server.port) as client:
        first = client.get(timeout=5)
        t0 = time.monotonic()
        got = receive(client, 11, timeout=5)
        elapsed = time.monotonic() - t0
    assert first is not None and len(got) == 10
    assert 0.2 <= elapsed < 1.5  # 10 gaps of 50 ms at twice the recorded speed: 0.25 s


def test_client_gives_up_on_a_foreign_server():
    listener = socket.socket()
    listener.bind((HOST, 0))
    listener.listen(1)

    def talk() -> None:
        conn, _ = listener.accept()
        conn.sendall(b"SSH-2.0-OpenSSH_9.0\r\n" + b"\0" * 32)
        time.sleep(0.5)
        conn.close()

    t = threading.Thread(target=talk, daemon=True)
    t.start()
    client = ScanClient(HOST, listener.getsockname()[1])
    try:
        assert wait_until(lambda: client.fatal is not None, 5)
        with pytest.raises(ProtocolMismatch, match="bad magic"):
            client.get(timeout=1)
    finally:
        client.close()
        listener.close()
        t.join(2)


def test_server_options_validated():
    with pytest.raises(ValueError, match="rate"):
        ScanServer([], HOST, 0, rate="fast")
    with pytest.raises(ValueError, match="rate"):
        ScanServer([], HOST, 0, rate=-1.0)


def test_hybridmap_run_maps_from_a_live_link(servers, tmp_path):
    """``[run] mode = "tcp"``: a server in another process streams the Intel excerpt; the run maps it and
    writes the contract with one trajectory line per scan received."""
    import json

    from hybridmap.cli import main
    from hybridmap.tum import read_tum

    server = servers(HEAD)
    out = tmp_path / "live"
    args = ["run", str(REPO / "configs" / "intel_log.toml"), "--out", str(out), "--quiet"]
    for o in ("run.mode=tcp", 'log.path=""', f"tcp.port={server.port}", "tcp.idle_timeout_s=5"):
        args += ["--set", o]
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["log"] == f"tcp://127.0.0.1:{server.port}" and report["status"] == "ok"
    assert report["mode"] == "tcp" and report["sensor_warnings"] == []
    records = list(CarmenReader(HEAD))
    assert report["tcp"]["received"] == len(records) and report["tcp"]["dropped"] == 0
    assert report["tcp"]["stale"] == 0  # the excerpt's 8 out-of-order places were sorted by the reader
    t, _ = read_tum(out / "trajectory.tum")
    assert len(t) == report["scans"] == len(records)
    assert report["keyframes"] >= 2
    # no server: one clear line, exit status 2
    bad = ["run", str(REPO / "configs" / "intel_log.toml"), "--out", str(tmp_path / "none"), "--quiet"]
    for o in ("run.mode=tcp", 'log.path=""', "tcp.port=1", "tcp.idle_timeout_s=1"):
        bad += ["--set", o]
    assert main(bad) == 2


# -- bad input from a peer: the connection is dropped with a logged reason naming the peer and the frame;
# nothing a mapper could misuse is delivered ---------------------------------------------------------------


class FakeServer:
    """Sends ``blob`` (crafted frames) to every client, reads its SUBSCRIBE, then closes."""

    def __init__(self, blob: bytes) -> None:
        self.blob = blob
        self.listener = socket.socket()
        self.listener.bind((HOST, 0))
        self.listener.listen(8)
        self.listener.settimeout(0.1)
        self.port = self.listener.getsockname()[1]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while not self.stop.is_set():
            try:
                conn, _ = self.listener.accept()
            except TimeoutError:
                continue
            with conn:
                conn.sendall(self.blob)
                conn.settimeout(1.0)
                with contextlib.suppress(OSError):  # the SUBSCRIBE: unread, closing would reset the link
                    conn.recv(1 << 16)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2)
        self.listener.close()

    def __enter__(self) -> FakeServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def hello_frame(**fields) -> bytes:
    hello = {"protocol": "hybridmap-scan-link", "version": 1, "stream_id": "fake", "heartbeat": 1.0}
    hello.update(fields)
    return encode_frame(HELLO, json.dumps(hello).encode())


def scan_frame(
    seq: int,
    ranges=(1.0, 2.0, np.inf),
    stamp: bytes = b"",
    inc: float = 0.25,
    t: float | None = None,
    a0: float = -0.5,
) -> bytes:
    """A SCAN frame, stamped ``10 + seq`` s unless ``t`` is given."""
    r = np.asarray(ranges, "<f4")
    t = 10.0 + seq if t is None else t
    fixed = SCAN_FIXED.pack(seq, t, 0.0, 0.0, 0.0, a0, inc, 5.0, r.size, len(stamp))
    return encode_frame(SCAN, fixed + stamp + r.tobytes())


def test_scan_payload_stamp_text_and_span_checked():
    """The stamp text goes as is into trajectory.tum (a newline in it broke the file); beams spanning more
    than a turn made the CLI fail with a traceback on the first scan (the sensor model's fov check)."""
    seq, rec = decode_scan(scan_frame(4, stamp=b"14.000000")[16:])
    assert seq == 4 and rec.stamp_text == "14.000000"
    for stamp in (b"x y\nz", b"99.5", b"\xff"):
        with pytest.raises(
            LinkError, match=r"SCAN 4: timestamp text .* is not a number equal to its timestamp"
        ):
            decode_scan(scan_frame(4, stamp=stamp)[16:])
    with pytest.raises(
        LinkError, match=r"SCAN 2: 4 beams 3\.0 rad apart span 9\.0000 rad, more than a full turn"
    ):
        decode_scan(scan_frame(2, ranges=(1.0, 2.0, 3.0, 4.0), inc=3.0)[16:])


@pytest.mark.parametrize(
    ("hello", "what"),
    [
        (hello_frame(heartbeat="fast"), "HELLO heartbeat 'fast'"),  # the receiver thread died (ValueError)
        (hello_frame(heartbeat=None), "HELLO heartbeat None"),  # (TypeError)
        (hello_frame(heartbeat=1e308), r"HELLO heartbeat 1e\+308"),  # (OverflowError in settimeout)
        (encode_frame(HELLO, b"{not json"), "HELLO is not JSON"),  # was retried for ever
    ],
    ids=["heartbeat-text", "heartbeat-null", "heartbeat-huge", "not-json"],
)
def test_bad_hello_is_a_protocol_mismatch(hello, what):
    with (
        FakeServer(hello + scan_frame(0)) as server,
        ScanClient(HOST, server.port, backoff=(0.05, 0.1)) as client,
    ):
        assert wait_until(lambda: client.fatal is not None, 5), client.error
        with pytest.raises(
            ProtocolMismatch, match=rf"^tcp://127\.0\.0\.1:{server.port} frame 1 \(no SCAN yet\): {what}"
        ):
            client.get(timeout=1)
        assert client.received == 0


def test_bad_frame_logged_naming_peer_and_frame(caplog):
    """A NaN range in SCAN 1 (frame 3 after HELLO and SCAN 0): the connection is dropped with a warning
    naming the server, the frame and the last good SCAN; only SCAN 0 reaches the queue."""
    blob = hello_frame() + scan_frame(0) + scan_frame(1, ranges=(1.0, np.nan, 2.0))
    with FakeServer(blob) as server, ScanClient(HOST, server.port, backoff=(5.0, 5.0)) as client:
        expected = rf"tcp://127\.0\.0\.1:{server.port} frame 3 \(after SCAN 0\): SCAN 1: NaN range at beam 1"

        def logged() -> bool:  # the receiver thread logs just after it sets the error (a race under load)
            return any(re.match(expected + r".*; reconnecting$", r.getMessage()) for r in caplog.records)

        with caplog.at_level("WARNING", logger="drivers.tcp_link"):
            assert wait_until(lambda: client.error is not None, 5)
            assert wait_until(logged, 5)
        assert isinstance(client.error, LinkError) and re.match(expected, str(client.error))
        assert client.received == 1 and client.get(timeout=0).scan.n == 3 and client.get(timeout=0) is None


def test_scan_angle_min_beyond_a_turn_is_refused():
    """angle_min 1e18 was delivered (float precision leaves no direction in it)."""
    with pytest.raises(LinkError, match=r"SCAN 3: angle_min must be within a turn of 0 .*got 1e\+18"):
        decode_scan(scan_frame(3, a0=1e18)[16:], "tcp://h:1")
    assert decode_scan(scan_frame(3, a0=-2 * np.pi)[16:])[1].scan.angle_min == -2 * np.pi


def test_stale_stamps_are_dropped_with_one_warning_per_run(caplog):
    """A SCAN stamped no later than the last one delivered (trajectory.tum went backwards) is dropped as tf2
    drops old data: counted in ``stale``, a warning naming the server, the frame, both SCANs and stamps at
    the first of a run, one at its end; a jump back by more than a second hints at a restart."""
    stamps = [10.0, 11.0, 11.0, 10.5, 5.0, 12.0, 1.0, 13.0]  # SCAN 2 repeats 1; 3, 4 earlier; 6 a reset
    blob = hello_frame() + b"".join(scan_frame(k, t=t) for k, t in enumerate(stamps))
    with (
        caplog.at_level("WARNING", logger="drivers.tcp_link"),
        FakeServer(blob) as server,
        ScanClient(HOST, server.port, backoff=(5.0, 5.0)) as client,
    ):
        assert wait_until(lambda: client.last_seq == 7, 5), client.error
        got = [client.get(timeout=0) for _ in range(4)]
        assert client.get(timeout=0) is None
    assert [r.timestamp for r in got] == [10.0, 11.0, 12.0, 13.0]
    assert client.stale == 4 and client.received == 4 and client.duplicates == client.gaps == 0
    src = rf"tcp://127\.0\.0\.1:{server.port}"
    expected = [
        rf"{src} frame 4: SCAN 2 stamped t=11\.000000 is not later than t=11\.000000 of SCAN 1, the last "
        r"delivered \(the same stamp: a repeated frame\?\): dropped, and so is each next SCAN until one is "
        r"stamped after it \(counted in 'stale'\)$",
        rf"{src}: 3 SCANs \(2 to 4\) dropped, stamped no later than SCAN 1; SCAN 5 is later$",
        rf"{src} frame 8: SCAN 6 stamped t=1\.000000 is not later than t=12\.000000 of SCAN 5, the last "
        r"delivered \(11\.000000 s earlier: a restarted sensor or a clock reset\?\): dropped",
    ]
    warnings = [r.getMessage() for r in caplog.records if r.name == "drivers.tcp_link"]
    assert len(warnings) == 3, warnings
    for pattern, message in zip(expected, warnings, strict=True):
        assert re.match(pattern, message), message


def test_client_port_validated():
    """Port 70000 killed the receiver thread (OverflowError); get() then waited out every timeout."""
    for port in (70000, 0, -1, "http"):
        with pytest.raises(ValueError, match=r"port an integer in 1\.\.65535"):
            ScanClient(HOST, port)


def test_hybridmap_run_against_bad_servers(tmp_path, capsys):
    """A server that does not speak the protocol: one line, exit status 2 (was a traceback and status 1).
    No scan at all: the line says why (the last connection error)."""
    from hybridmap.cli import main

    def run(port: int) -> tuple[int, str]:
        args = ["run", str(REPO / "configs" / "intel_log.toml"), "--out", str(tmp_path / "o"), "--quiet"]
        for o in ("run.mode=tcp", 'log.path=""', f"tcp.port={port}", "tcp.idle_timeout_s=1"):
            args += ["--set", o]
        code = main(args)
        return code, capsys.readouterr().err.strip().splitlines()[-1]

    with FakeServer(b"SSH-2.0-OpenSSH_9.0\r\n" + b"\0" * 32) as server:
        code, line = run(server.port)
    assert code == 2
    assert line.startswith(
        f"hybridmap: error: tcp://127.0.0.1:{server.port} frame 1 (no SCAN yet): bad magic"
    )
    with FakeServer(hello_frame() + scan_frame(0, stamp=b"not a time")) as server:
        code, line = run(server.port)
    assert code == 2
    assert line.endswith(
        f"holds no scan in 1 s (last connection error: tcp://127.0.0.1:{server.port} frame 2 (no SCAN yet): "
        "SCAN 0: timestamp text 'not a time' is not a number equal to its timestamp 10.0)"
    )
    with FakeServer(hello_frame() + scan_frame(0, a0=1e18)) as server:
        code, line = run(server.port)
    assert code == 2
    assert f"tcp://127.0.0.1:{server.port} frame 2 (no SCAN yet): SCAN 0: angle_min must be within" in line


def test_only_a_record_number_resumes_a_stream():
    """SUBSCRIBE's resume_after is a record number (-1: from the start); JSON true (a Python int too) or
    a number below -1 starts from the beginning, as a foreign stream id does."""
    with ScanServer([make_record(0)], HOST, 0, stream_id="s") as server:
        for value, expected in (("5", 5), ("-1", -1), ("true", -1), ("-7", -1), ('"3"', -1), ("2.0", -1)):
            a, b = socket.socketpair()
            with a, b:
                a.sendall(encode_frame(SUBSCRIBE, f'{{"stream_id": "s", "resume_after": {value}}}'.encode()))
                assert server._read_subscribe(b) == expected, value


# -- a failing source, impossible odometry, a bad log to serve: the reason reaches the client's user -------


def _bad_log(tmp_path: Path, k: int, field: int, value: str) -> tuple[Path, int]:
    """The excerpt with field ``field`` (1-based) of its FLASER number ``k`` set to ``value``; the line."""
    lines = HEAD.read_text(encoding="utf-8").splitlines()
    i = [j for j, ln in enumerate(lines) if ln.startswith("FLASER")][k]
    f = lines[i].split()
    f[field - 1] = value
    lines[i] = " ".join(f)
    p = tmp_path / "bad.clf"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p, i + 1


def test_source_failure_reaches_the_client_as_an_error_frame(tmp_path):
    """A source that fails mid-stream ended with a normal END: the client took 139 of 199 scans for the
    whole log. Now ERROR (type 6) precedes END; the client delivers what came and then raises its reason;
    a client joining after the failure gets the same."""
    from drivers.tcp_link import SourceFailed

    log, line = _bad_log(tmp_path, 40, 10, "-1")
    reason = rf"{re.escape(str(log))}:{line}: FLASER reading 7 is -1\.0: ranges must be > 0"
    with ScanServer(CarmenReader(log), HOST, 0) as server:
        with ScanClient(HOST, server.port) as client:
            got = []
            with pytest.raises(
                SourceFailed,
                match=rf"^tcp://127\.0\.0\.1:{server.port}: the server's scan source failed after (\d+) "
                rf"records: {reason}",
            ):
                while (rec := client.get(timeout=5)) is not None:
                    got.append(rec)
            assert client.finished and client.reconnects == 0
            assert len(got) == server.total == client.received and 20 <= len(got) < 40
        with ScanClient(HOST, server.port) as late, pytest.raises(SourceFailed, match=reason):
            late.get(timeout=5)


def test_hybridmap_run_ends_with_the_servers_reason(servers, tmp_path, capsys):
    """The report's case: exit 0, status ok, termination "end of log" from part of the log; and, when the
    source fails before any record, only "holds no scan" without the server's reason."""
    from hybridmap.cli import main

    for k, field, value, what in (
        (40, 10, "-1", "FLASER reading 7 is -1.0"),
        (0, 186, "nan", "FLASER odom_x (field 186) is nan"),
    ):
        log, line = _bad_log(tmp_path, k, field, value)
        server = servers(log)
        args = ["run", str(REPO / "configs" / "intel_log.toml"), "--out", str(tmp_path / "o"), "--quiet"]
        for o in ("run.mode=tcp", 'log.path=""', f"tcp.port={server.port}", "tcp.idle_timeout_s=5"):
            args += ["--set", o]
        assert main(args) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        assert err[0].startswith(
            f"hybridmap: error: tcp://127.0.0.1:{server.port}: the server's scan source failed after "
        ), err[0]
        assert f"records: {log}:{line}: {what}" in err[0]
        report = json.loads((tmp_path / "o" / "report.json").read_text())
        assert report["status"] == "failed"


def _scan_with_pose(seq: int, x: float, theta: float = 0.0) -> bytes:
    r = np.full(3, 2.0, "<f4")
    fixed = SCAN_FIXED.pack(seq, 10.0 + seq, x, 0.0, theta, -0.5, 0.25, 5.0, r.size, 0)
    return encode_frame(SCAN, fixed + r.tobytes())


def test_scan_with_impossible_odometry_is_refused_and_ends_the_run(tmp_path, capsys):
    """SCAN 1 with pose x = 1e300: OverflowError in the mapper before; now the frame is refused naming the
    SCAN, and a run whose link then goes quiet ends with that error, not a map of SCAN 0 alone."""
    from hybridmap.cli import main

    with pytest.raises(LinkError, match=r"SCAN 1: odometry x is 1e\+300, beyond the 1e\+07 m"):
        decode_scan(_scan_with_pose(1, 1e300)[16:])
    with pytest.raises(LinkError, match=r"SCAN 2: odometry theta is 1e\+300, beyond the 1e\+07 rad"):
        decode_scan(_scan_with_pose(2, 0.0, 1e300)[16:])
    assert decode_scan(_scan_with_pose(3, 1e5)[16:])[1].odom_pose[0] == 1e5
    blob = hello_frame() + _scan_with_pose(0, 0.0) + _scan_with_pose(1, 1e300) + _scan_with_pose(2, 0.0)
    with FakeServer(blob) as server:
        args = ["run", str(REPO / "configs" / "intel_log.toml"), "--out", str(tmp_path / "o"), "--quiet"]
        for o in ("run.mode=tcp", 'log.path=""', f"tcp.port={server.port}", "tcp.idle_timeout_s=1"):
            args += ["--set", o]
        code = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[-1].startswith(
        f"hybridmap: error: tcp://127.0.0.1:{server.port} frame 3 (after SCAN 0): SCAN 1: odometry x is "
        "1e+300"
    ), err
    assert err[-1].endswith("; no scan followed in 1 s (1 received)")
    # the same bad frame on every reconnection is warned about once
    assert sum("; reconnecting" in e for e in err) <= 1, err


def test_serve_a_missing_or_unknown_log_is_one_line(tmp_path, capsys):
    """A raw traceback ending in LogError before."""
    from drivers.tcp_link import main

    proc = subprocess.run(
        [sys.executable, "-m", "drivers.tcp_link", "serve", str(tmp_path / "none.clf")],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"python -m drivers.tcp_link: error: {tmp_path / 'none.clf'}: no such file or directory"
    ]
    (tmp_path / "notes.txt").write_text("hello\n")
    assert main(["serve", str(tmp_path / "notes.txt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"python -m drivers.tcp_link: error: {tmp_path / 'notes.txt'}: unknown log format (expected a "
        "CARMEN .clf/.log, a ROS 1 .bag or a ROS 2 bag)"
    ]


def test_a_protocol_mismatch_is_one_line_under_quiet(tmp_path):
    """``hybridmap run --quiet`` against a server that does not speak the protocol: one error line on
    stderr, exit 2 (the client's 'giving up' log line came first, at error level). In a process of its
    own: pytest's log capture would hide a log line."""
    import subprocess
    import sys

    cfg = tmp_path / "c.toml"
    with FakeServer(encode_frame(HELLO, b"{not json")) as server:
        cfg.write_text(f"[run]\nmode = 'tcp'\n[tcp]\nport = {server.port}\nidle_timeout_s = 2\n")
        out = str(tmp_path / "o")
        args = [sys.executable, "-m", "hybridmap.cli", "run", str(cfg), "--out", out, "--quiet"]
        done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    err = [ln for ln in done.stderr.strip().splitlines() if ln]
    assert done.returncode == 2 and len(err) == 1, err
    assert "HELLO is not JSON" in err[0]
