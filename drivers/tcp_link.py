"""Live scan link over TCP: the paper's sensor server (Section 7.1) and a non-blocking client.

:class:`ScanServer` streams :class:`~drivers.log_source.LogRecord` s from any driver (a CARMEN log, a ROS
bag, the simulator's ``SensorReading`` s, a real scanner's adapter) to every connected client, paced by
the recorded timestamps if asked. :class:`ScanClient` receives them in a background thread that
reconnects with backoff and keeps the newest records in a bounded queue, so the mapper's ``get(timeout)``
never waits longer than it asked. The wire format (length-prefixed little-endian frames with a magic and
version header) is specified in ``docs/tcp_wire_format.md``.

    python -m drivers.tcp_link serve LOG [--port P] [--rate recorded|FACTOR]   # stream a log
    python -m drivers.tcp_link listen HOST PORT [-n N]                         # print what arrives
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import socket
import struct
import sys
import threading
import time
import uuid
import zlib
from collections import deque
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from drivers.log_source import LogError, LogRecord, as_record, odometry_problem
from drivers.scan import Scan, ScanError

__all__ = [
    "LinkError",
    "ProtocolMismatch",
    "ScanClient",
    "ScanServer",
    "SourceFailed",
    "decode_scan",
    "encode_frame",
    "encode_scan",
    "read_frame",
]

log = logging.getLogger(__name__)

MAGIC = b"HMLS"
VERSION = 1
HELLO, SUBSCRIBE, SCAN, HEARTBEAT, END, ERROR = 1, 2, 3, 4, 5, 6
HEADER = struct.Struct("<4sHHII")  # magic, version, type, payload length, crc32
SCAN_FIXED = struct.Struct("<Qd3ddddIH")  # seq, t, x, y, theta, angle_min, increment, range_max, n, k
MAX_PAYLOAD = 64 << 20
MAX_HEARTBEAT = 3600.0  # s; a HELLO announcing a longer (or no finite positive) heartbeat is refused
PROTOCOL = "hybridmap-scan-link"
CLOCK_JUMP = 1.0  # s; a SCAN stamped this much before the last delivered one hints at a restart


class LinkError(ConnectionError):
    """A corrupted or inconsistent frame: the connection is dropped (a client reconnects)."""


class ProtocolMismatch(LinkError):
    """A peer that does not speak this protocol (wrong magic, version or HELLO): a client gives up."""


class SourceFailed(LinkError):
    """The server's scan source failed (its ERROR frame): the stream is incomplete, a client stops and
    ``get`` raises this once the records received before are consumed."""


# -- wire format ----------------------------------------------------------------------------------------


def encode_frame(kind: int, payload: bytes = b"") -> bytes:
    """One frame: 16-byte header (magic, version, type, length, CRC-32) + payload."""
    return HEADER.pack(MAGIC, VERSION, kind, len(payload), zlib.crc32(payload)) + payload


def _json_frame(kind: int, obj: dict[str, Any]) -> bytes:
    return encode_frame(kind, json.dumps(obj, separators=(",", ":")).encode("utf-8"))


def encode_scan(seq: int, rec: LogRecord) -> bytes:
    """A SCAN frame for record number ``seq``."""
    s = rec.scan
    stamp = rec.stamp_text.encode("ascii")
    x, y, th = (float(v) for v in rec.odom_pose)
    fixed = SCAN_FIXED.pack(
        seq, rec.timestamp, x, y, th, s.angle_min, s.angle_increment, s.range_max, s.n, len(stamp)
    )
    return encode_frame(SCAN, fixed + stamp + s.ranges.astype("<f4").tobytes())


def decode_scan(payload: bytes, source: str = "") -> tuple[int, LogRecord]:
    """``(seq, record)`` from a SCAN payload; LinkError if it is inconsistent."""
    if len(payload) < SCAN_FIXED.size:
        raise LinkError(
            f"SCAN payload of {len(payload)} bytes, shorter than its fixed part ({SCAN_FIXED.size} bytes)"
        )
    seq, t, x, y, th, a0, inc, rmax, n, k = SCAN_FIXED.unpack_from(payload)
    if len(payload) != SCAN_FIXED.size + k + 4 * n:
        raise LinkError(
            f"SCAN payload of {len(payload)} bytes, expected {SCAN_FIXED.size + k + 4 * n} "
            f"for {n} ranges and a {k}-byte stamp"
        )
    stamp = payload[SCAN_FIXED.size : SCAN_FIXED.size + k].decode("ascii", "replace")
    ranges = np.frombuffer(payload, dtype="<f4", count=n, offset=SCAN_FIXED.size + k).astype(float)
    problem = odometry_problem((x, y, th))
    if problem is not None:
        raise LinkError(f"SCAN {seq}: {problem}")
    try:
        scan = Scan(ranges, a0, inc, rmax, t, source=f"{source}#{seq}")
        rec = LogRecord(t, scan, np.array([x, y, th]), stamp)
    except (ScanError, ValueError) as err:
        raise LinkError(f"SCAN {seq}: {err}") from None
    if stamp and not _is_stamp_of(stamp, t):  # it is written as is to trajectory.tum
        raise LinkError(f"SCAN {seq}: timestamp text {stamp!r} is not a number equal to its timestamp {t!r}")
    return seq, rec


def _is_stamp_of(text: str, t: float) -> bool:
    """Whether ``text`` is one printable ASCII word that reads as ``t`` (to 1 ms)."""
    if not (text.isascii() and text.isprintable()) or " " in text:
        return False
    try:
        return abs(float(text) - t) <= 1e-3
    except ValueError:
        return False


def read_frame(fh: BinaryIO) -> tuple[int, bytes] | None:
    """The next ``(type, payload)`` from a buffered socket file; None at a clean end of stream."""
    head = fh.read(HEADER.size)
    if not head:
        return None
    if len(head) < HEADER.size:
        raise LinkError(f"connection closed inside a frame header ({len(head)} of {HEADER.size} bytes)")
    magic, version, kind, length, crc = HEADER.unpack(head)
    if magic != MAGIC:
        raise ProtocolMismatch(f"bad magic {magic!r} (expected {MAGIC!r}): not a scan link")
    if version != VERSION:
        raise ProtocolMismatch(f"protocol version {version}, this side speaks {VERSION}")
    if length > MAX_PAYLOAD:
        raise LinkError(f"frame of {length} bytes exceeds the {MAX_PAYLOAD}-byte limit")
    payload = fh.read(length) if length else b""
    if len(payload) < length:
        raise LinkError(f"connection closed inside a frame of type {kind} ({len(payload)} of {length} bytes)")
    if zlib.crc32(payload) != crc:
        raise LinkError(f"CRC mismatch on a frame of type {kind}")
    return kind, payload


def _json(payload: bytes, what: str, error: type[LinkError] = LinkError) -> dict[str, Any]:
    try:
        obj = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise error(f"{what} is not JSON: {err}") from None
    if not isinstance(obj, dict):
        raise error(f"{what} is not a JSON object")
    return obj


def _heartbeat(hello: dict[str, Any]) -> float:
    """The HELLO's heartbeat (s); ProtocolMismatch unless a number in (0, MAX_HEARTBEAT]."""
    hb = hello.get("heartbeat", 1.0)
    if isinstance(hb, bool) or not isinstance(hb, int | float) or not 0 < hb <= MAX_HEARTBEAT:
        raise ProtocolMismatch(f"HELLO heartbeat {hb!r}: expected seconds in (0, {MAX_HEARTBEAT:g}]")
    return float(hb)


# -- server ---------------------------------------------------------------------------------------------


def _speed(rate: Any) -> float | None:
    if rate is None:
        return None
    if rate == "recorded":
        return 1.0
    if isinstance(rate, int | float) and math.isfinite(rate) and rate > 0:
        return float(rate)
    raise ValueError(f"rate must be None, 'recorded' or a speed factor > 0, got {rate!r}")


def default_stream_id(source: Any) -> str:
    """Stable id for sources read from a file (same file -> same id, so clients can resume), else random."""
    path = getattr(source, "path", None)
    if path is not None:
        p = Path(path).resolve()
        size = p.stat().st_size if p.is_file() else 0
        return f"{type(source).__name__}:{p}:{size}"
    return f"live:{uuid.uuid4().hex}"


class _Peer:
    """One connected client: its socket and bounded send queue (drops the oldest frame when full)."""

    def __init__(self, sock: socket.socket, addr: Any, maxlen: int) -> None:
        self.sock = sock
        self.addr = addr
        self.maxlen = maxlen
        self.frames: deque[bytes] = deque()
        self.cond = threading.Condition()
        self.dropped = 0
        self.ended = False

    def push(self, frame: bytes, last: bool = False) -> None:
        with self.cond:
            if len(self.frames) >= self.maxlen:
                self.frames.popleft()
                self.dropped += 1
            self.frames.append(frame)
            self.ended = self.ended or last
            self.cond.notify()


class ScanServer:
    """Stream records of ``source`` to TCP clients (the wire format of ``docs/tcp_wire_format.md``).

    Args:
        source: any iterable of LogRecord (or simulator ``SensorReading`` / ``(scan, pose)``), iterated once.
        host, port: where to listen (``port=0``: a free port, see :attr:`port`). The socket is bound in
            the constructor.
        rate: ``None`` (as fast as the source yields), ``"recorded"`` (the records' timestamps) or a speed
            factor (``4.0``: four times faster than recorded).
        stream_id: names the record sequence for resuming (default: from the source's file, else random).
        wait_for_client: start streaming when the first client has subscribed (default) or at once.
        queue_size: frames queued per client before the oldest is dropped (``dropped``).
        heartbeat: seconds of silence after which a HEARTBEAT frame is sent.
        send_timeout: a client that accepts no data for this long is disconnected.

    A client drops a record stamped no later than the one it got before (``ScanClient.stale``): a source's
    records must carry increasing timestamps (a ``(scan, pose)`` pair carries the scan's).

    ``start()`` runs :meth:`serve_forever` in a thread; ``stop()`` ends it. Counters: ``produced``,
    ``dropped``, ``connections``, ``finished``, ``error`` (an exception the source raised).
    """

    def __init__(
        self,
        source: Iterable[Any],
        host: str = "127.0.0.1",
        port: int = 0,
        rate: float | str | None = None,
        *,
        stream_id: str | None = None,
        wait_for_client: bool = True,
        queue_size: int = 4096,
        heartbeat: float = 1.0,
        send_timeout: float = 10.0,
    ) -> None:
        self.speed = _speed(rate)
        self.rate = rate
        if queue_size < 1 or not 0 < heartbeat <= MAX_HEARTBEAT or not send_timeout > 0:
            raise ValueError(
                f"queue_size must be >= 1, heartbeat in (0, {MAX_HEARTBEAT:g}] s, send_timeout > 0"
            )
        self.source = source
        self.stream_id = stream_id or default_stream_id(source)
        self.wait_for_client = wait_for_client
        self.queue_size = int(queue_size)
        self.heartbeat = float(heartbeat)
        self.send_timeout = float(send_timeout)
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind((host, port))
            self._listener.listen(16)
        except OSError:
            self._listener.close()
            raise
        self._listener.settimeout(0.1)
        self.host = host
        self._stop = threading.Event()
        self._subscribed = threading.Event()
        self._lock = threading.Lock()
        self._peers: list[_Peer] = []
        self._threads: list[threading.Thread] = []
        self._thread: threading.Thread | None = None
        self._resume = -1
        self.produced = 0
        self.total = 0
        self.connections = 0
        self.finished = False
        self.error: BaseException | None = None
        self._dropped_gone = 0

    @property
    def port(self) -> int:
        return int(self._listener.getsockname()[1])

    @property
    def dropped(self) -> int:
        """Frames dropped from full client send queues (all clients, past and present)."""
        with self._lock:
            return self._dropped_gone + sum(p.dropped for p in self._peers)

    @property
    def clients(self) -> int:
        with self._lock:
            return len(self._peers)

    def start(self) -> ScanServer:
        """Serve in a background thread; returns self."""
        if self._thread is None:
            self._thread = threading.Thread(target=self.serve_forever, name="ScanServer", daemon=True)
            self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Stop streaming, close every connection and the listening socket."""
        self._stop.set()
        with self._lock:
            peers = list(self._peers)
        for p in peers:
            with p.cond:
                p.cond.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        with contextlib.suppress(OSError):
            self._listener.close()

    def __enter__(self) -> ScanServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def serve_forever(self) -> None:
        """Accept clients and stream until :meth:`stop` (the source's end does not stop the server)."""
        producer = threading.Thread(target=self._produce, name="ScanServer-producer", daemon=True)
        producer.start()
        try:
            while not self._stop.is_set():
                try:
                    sock, addr = self._listener.accept()
                except TimeoutError:
                    continue
                except OSError:
                    break
                self.connections += 1
                t = threading.Thread(
                    target=self._serve_peer, args=(sock, addr), daemon=True, name=f"ScanServer-peer-{addr}"
                )
                t.start()
                self._threads = [x for x in self._threads if x.is_alive()] + [t]
        finally:
            self._stop.set()
            with contextlib.suppress(OSError):
                self._listener.close()
            producer.join(2.0)
            with self._lock:
                peers = list(self._peers)
            for p in peers:  # unblock senders stuck on clients that do not read
                with contextlib.suppress(OSError):
                    p.sock.shutdown(socket.SHUT_RDWR)
            for t in self._threads:
                t.join(2.0)

    # -- producer ------------------------------------------------------------------------------------

    def _produce(self) -> None:
        if self.wait_for_client:
            while not self._subscribed.wait(0.05):
                if self._stop.is_set():
                    return
        seq = 0
        wall0 = log0 = None
        try:
            for item in self.source:
                if self._stop.is_set():
                    return
                if seq <= self._resume:  # a resuming client already has these
                    seq += 1
                    continue
                rec = as_record(item)
                if self.speed is not None:
                    if wall0 is None:
                        wall0, log0 = time.monotonic(), rec.timestamp
                    delay = wall0 + (rec.timestamp - log0) / self.speed - time.monotonic()
                    if delay > 0 and self._stop.wait(delay):
                        return
                self._broadcast(encode_scan(seq, rec))
                seq += 1
                self.produced += 1
        except Exception as err:  # a broken source ends the stream; the error is kept for the caller
            log.error("scan source failed after %d records: %s", seq, err)
            self.error = err
        with self._lock:
            self.finished = True
            self.total = seq
            end = self._last_frames()
            for p in self._peers:
                p.push(end, last=True)

    def _last_frames(self) -> bytes:
        """END, preceded by ERROR when the source failed (clients of this version stop with its reason;
        older ones skip the unknown type and see END)."""
        end = encode_frame(END, struct.pack("<Q", self.total))
        if self.error is None:
            return end
        reason = " ".join(str(self.error).split()) or type(self.error).__name__
        return _json_frame(ERROR, {"records": self.total, "error": reason}) + end

    def _broadcast(self, frame: bytes) -> None:
        with self._lock:
            peers = list(self._peers)
        for p in peers:
            p.push(frame)

    # -- one client ----------------------------------------------------------------------------------

    def _hello(self) -> bytes:
        return _json_frame(
            HELLO,
            {
                "protocol": PROTOCOL,
                "version": VERSION,
                "stream_id": self.stream_id,
                "source": str(getattr(self.source, "path", type(self.source).__name__)),
                "rate": self.rate,
                "heartbeat": self.heartbeat,
            },
        )

    def _serve_peer(self, sock: socket.socket, addr: Any) -> None:
        peer = _Peer(sock, addr, self.queue_size)
        try:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.settimeout(self.send_timeout)
            sock.sendall(self._hello())
            resume = self._read_subscribe(sock)
            with self._lock:
                if self.wait_for_client and not self._subscribed.is_set():
                    self._resume = resume  # the producer has not started: it can skip what the client has
                if self.finished:
                    peer.push(self._last_frames(), last=True)
                self._peers.append(peer)
            self._subscribed.set()
            self._send_loop(peer)
        except OSError as err:  # LinkError included
            log.info("client %s: %s", addr, err)
        finally:
            with self._lock:
                if peer in self._peers:
                    self._peers.remove(peer)
                    self._dropped_gone += peer.dropped
            with contextlib.suppress(OSError):
                sock.close()

    def _read_subscribe(self, sock: socket.socket) -> int:
        """The client's ``resume_after`` if it resumes this stream, else -1. A client must answer HELLO
        with SUBSCRIBE within ``send_timeout``; otherwise it is disconnected."""
        with sock.makefile("rb") as fh:
            frame = read_frame(fh)
        if frame is None:
            raise ConnectionError("closed before SUBSCRIBE")
        kind, payload = frame
        if kind != SUBSCRIBE:
            raise LinkError(f"expected SUBSCRIBE, got a frame of type {kind}")
        sub = _json(payload, "SUBSCRIBE")
        if sub.get("stream_id") != self.stream_id:
            return -1
        resume = sub.get("resume_after", -1)
        # a JSON true is a Python int too; a count below -1 is no record number
        ok = isinstance(resume, int) and not isinstance(resume, bool) and resume >= -1
        return resume if ok else -1

    def _send_loop(self, peer: _Peer) -> None:
        while not self._stop.is_set():
            with peer.cond:
                if not peer.frames:
                    peer.cond.wait(self.heartbeat)
                frames = list(peer.frames)
                peer.frames.clear()
                ended = peer.ended
            if not frames:
                peer.sock.sendall(encode_frame(HEARTBEAT))
                continue
            peer.sock.sendall(b"".join(frames))
            if ended:
                with contextlib.suppress(OSError):
                    peer.sock.shutdown(socket.SHUT_WR)
                return


# -- client ---------------------------------------------------------------------------------------------


class ScanClient:
    """Receive scans from a :class:`ScanServer` in a background thread.

    Args:
        host, port: the server.
        maxlen: records kept; when full the oldest is dropped (``dropped``), so a slow consumer always
            gets recent scans and never blocks the receiver or the server.
        backoff: (first, largest) wait in seconds between reconnection attempts (doubling).
        connect_timeout: seconds for one connection attempt and for the HELLO (generous: a loaded machine).

    ``get(timeout)`` returns the oldest queued record, or None after ``timeout`` seconds (``0``: do not
    wait; ``None``: until a record, the END of the stream or :meth:`close`). Iterating yields records until
    the stream has ended and the queue is empty (see :meth:`records` for an idle timeout).

    Records come out with increasing timestamps: a SCAN stamped no later than the last one delivered (a
    repeated frame, a clock that jumped back, a restarted sensor) is dropped, as tf2 drops old and
    repeated data, and counted in ``stale``; the first of a run of them is logged as a warning naming the
    server, the frame, both SCANs and both stamps (and the run's length when it ends).

    An ERROR frame (the server's scan source failed) ends the stream like END, but ``get`` (and so
    iterating) raises :class:`SourceFailed` with the server's reason once the queue is empty, so a
    truncated stream never passes for a complete one.

    Counters: ``received``, ``dropped``, ``duplicates``, ``gaps``, ``stale``, ``reconnects``,
    ``connected``, ``finished``, ``last_seq``, ``hello`` (the server's HELLO), ``error`` (the last
    connection problem), ``failed`` (the SourceFailed of an ERROR frame, or None), ``broken`` (the
    LinkError of the last bad frame when no record was delivered after it, else None: a stream that goes
    quiet then ended on a frame that could not be read).
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        maxlen: int = 100,
        backoff: tuple[float, float] = (0.05, 2.0),
        connect_timeout: float = 5.0,
    ) -> None:
        if maxlen < 1:
            raise ValueError(f"maxlen must be >= 1, got {maxlen}")
        try:
            port = int(port)
        except (TypeError, ValueError):
            port = -1
        if not isinstance(host, str) or not 0 < port < 65536:
            raise ValueError(f"host must be a string and port an integer in 1..65535, got {host!r}, {port!r}")
        self.host, self.port = host, port
        self.source = f"tcp://{host}:{port}"
        self._frame = 0  # frames read on the current connection (HELLO is frame 1)
        self.maxlen = int(maxlen)
        self.backoff = (float(backoff[0]), float(backoff[1]))
        self.connect_timeout = float(connect_timeout)
        self._queue: deque[LogRecord] = deque()
        self._cond = threading.Condition()
        self._closed = threading.Event()
        self._sock: socket.socket | None = None
        self.received = self.dropped = self.duplicates = self.gaps = self.reconnects = 0
        self.stale = 0
        self._newest: tuple[int, float] | None = None  # (seq, timestamp) of the last record delivered
        self._stale_run: list[int] = []  # first seq, last seq, count of the current run of stale SCANs
        self.connected = False
        self.finished = False
        self.fatal: ProtocolMismatch | None = None
        self.failed: SourceFailed | None = None
        self.broken: LinkError | None = None
        self.error: BaseException | None = None
        self.last_seq = -1
        self.stream_id: str | None = None
        self.hello: dict[str, Any] = {}
        self._thread = threading.Thread(target=self._run, name=f"ScanClient-{host}:{port}", daemon=True)
        self._thread.start()

    # -- consumer side -------------------------------------------------------------------------------

    def get(self, timeout: float | None = None) -> LogRecord | None:
        """The oldest queued record; None on timeout, at the end of the stream, or after close().
        Raises :class:`SourceFailed` at the end of a stream the server's source broke off, and
        :class:`ProtocolMismatch` when the server does not speak the protocol."""
        deadline = None if timeout is None else time.monotonic() + max(0.0, timeout)
        with self._cond:
            while not self._queue:
                if self._closed.is_set():
                    return None
                if self.finished:
                    if self.failed is not None:
                        raise self.failed
                    return None
                if self.fatal is not None:
                    raise self.fatal
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return None
                self._cond.wait(remaining)
            return self._queue.popleft()

    def get_latest(self, timeout: float | None = None) -> LogRecord | None:
        """The newest record, discarding older queued ones (counted in ``dropped``)."""
        first = self.get(timeout)
        if first is None:
            return None
        with self._cond:
            if self._queue:
                self.dropped += len(self._queue)
                first = self._queue.pop()
                self._queue.clear()
        return first

    def records(self, idle_timeout: float | None = None) -> Iterator[LogRecord]:
        """Yield records until the stream ends (or ``idle_timeout`` seconds pass without one)."""
        while (rec := self.get(idle_timeout)) is not None:
            yield rec

    def __iter__(self) -> Iterator[LogRecord]:
        return self.records()

    def __len__(self) -> int:
        with self._cond:
            return len(self._queue)

    def close(self, timeout: float = 2.0) -> None:
        """Stop the receiver thread and close the connection."""
        self._closed.set()
        sock = self._sock
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
        with self._cond:
            self._cond.notify_all()
        self._thread.join(timeout)

    def __enter__(self) -> ScanClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- receiver thread -----------------------------------------------------------------------------

    def _run(self) -> None:
        delay = self.backoff[0]
        first = True
        while not self._closed.is_set():
            try:
                sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout)
            except OSError as err:
                self.error = err
                log.debug("%s: %s", self.source, err)
                if self._closed.wait(delay):
                    break
                delay = min(2 * delay, self.backoff[1])
                continue
            self._sock = sock
            if not first:
                self.reconnects += 1
            first = False
            try:
                if self._session(sock):
                    delay = self.backoff[0]
            except ProtocolMismatch as err:
                self.error = self.fatal = self._located(err)
                # info: the caller raises self.fatal (hybridmap run prints it as its one error line)
                log.info("%s; giving up", self.fatal)
                break
            except LinkError as err:  # a corrupted frame: reconnect
                located = self._located(err)
                again = self.broken is not None and str(self.broken) == str(located)
                self.error = self.broken = located
                # the same bad frame again after a reconnection (a server replaying it): said once
                log.log(logging.DEBUG if again else logging.WARNING, "%s; reconnecting", self.error)
            except OSError as err:
                self.error = err
                log.warning("%s: %s; reconnecting", self.source, err)
            finally:
                self.connected = False
                self._sock = None
                with contextlib.suppress(OSError):
                    sock.close()
            if self.finished:
                break
            if self._closed.wait(delay):
                break
            delay = min(2 * delay, self.backoff[1])
        with self._cond:
            self._cond.notify_all()

    def _located(self, err: LinkError) -> LinkError:
        """``err`` naming the server, the frame of the connection and the last SCAN received."""
        last = "no SCAN yet" if self.last_seq < 0 else f"after SCAN {self.last_seq}"
        return type(err)(f"{self.source} frame {self._frame} ({last}): {err}")

    def _session(self, sock: socket.socket) -> bool:
        """One connection: HELLO, SUBSCRIBE, then frames until END / EOF. True if HELLO arrived."""
        sock.settimeout(self.connect_timeout)
        self._frame = 1
        with sock.makefile("rb", buffering=1 << 16) as fh:
            frame = read_frame(fh)
            if frame is None or frame[0] != HELLO:
                raise ProtocolMismatch("the server did not start with HELLO")
            hello = _json(frame[1], "HELLO", ProtocolMismatch)
            if hello.get("protocol") != PROTOCOL:
                raise ProtocolMismatch(f"HELLO from a {hello.get('protocol')!r} server, not {PROTOCOL}")
            heartbeat = _heartbeat(hello)
            if hello.get("stream_id") != self.stream_id:
                self.stream_id, self.last_seq = hello.get("stream_id"), -1
            self.hello = hello
            sock.sendall(_json_frame(SUBSCRIBE, {"stream_id": self.stream_id, "resume_after": self.last_seq}))
            sock.settimeout(max(3.0 * heartbeat, 0.5))
            self.connected = True
            while not self._closed.is_set():
                self._frame += 1
                frame = read_frame(fh)
                if frame is None:
                    return True
                kind, payload = frame
                if kind == SCAN:
                    self._deliver(*decode_scan(payload, self.source))
                elif kind == ERROR:
                    self._source_failed(payload)
                    return True
                elif kind == END:
                    with self._cond:
                        self.finished = True
                        self._cond.notify_all()
                    return True
        return True

    def _source_failed(self, payload: bytes) -> None:
        """An ERROR frame: the stream ends with the server's reason (``failed``)."""
        obj = _json(payload, "ERROR")
        n, reason = obj.get("records"), obj.get("error")
        after = f" after {n} records" if isinstance(n, int) and not isinstance(n, bool) else ""
        reason = " ".join(str(reason).split()) if reason else "no reason given"
        with self._cond:
            self.failed = SourceFailed(f"{self.source}: the server's scan source failed{after}: {reason}")
            self.error = self.failed
            self.finished = True
            self._cond.notify_all()

    def _deliver(self, seq: int, rec: LogRecord) -> None:
        if seq <= self.last_seq:
            self.duplicates += 1
            return
        if self.last_seq >= 0 and seq > self.last_seq + 1:
            self.gaps += seq - self.last_seq - 1
        self.last_seq = seq
        newest = self._newest
        if newest is not None and not rec.timestamp > newest[1]:
            self._drop_stale(seq, rec.timestamp, newest)
            return
        if newest is not None and self._stale_run:
            first, last, n = self._stale_run
            self._stale_run = []
            if n > 1:
                log.warning(
                    "%s: %d SCANs (%d to %d) dropped, stamped no later than SCAN %d; SCAN %d is later",
                    self.source,
                    n,
                    first,
                    last,
                    newest[0],
                    seq,
                )
        self._newest = (seq, rec.timestamp)
        self.broken = None
        with self._cond:
            if len(self._queue) >= self.maxlen:
                self._queue.popleft()
                self.dropped += 1
            self._queue.append(rec)
            self.received += 1
            self._cond.notify()

    def _drop_stale(self, seq: int, t: float, newest: tuple[int, float]) -> None:
        """Drop SCAN ``seq`` stamped ``t``, no later than ``newest`` (seq, stamp), the last record delivered;
        warn at the first of a run of them."""
        self.stale += 1
        if self._stale_run:
            self._stale_run[1:] = [seq, self._stale_run[2] + 1]
            return
        self._stale_run = [seq, seq, 1]
        back = newest[1] - t
        if back == 0:
            how = "the same stamp: a repeated frame?"
        elif back > CLOCK_JUMP:
            how = f"{back:.6f} s earlier: a restarted sensor or a clock reset?"
        else:
            how = f"{back:.6f} s earlier"
        log.warning(
            "%s frame %d: SCAN %d stamped t=%.6f is not later than t=%.6f of SCAN %d, the last delivered "
            "(%s): dropped, and so is each next SCAN until one is stamped after it (counted in 'stale')",
            self.source,
            self._frame,
            seq,
            t,
            newest[1],
            newest[0],
            how,
        )


# -- command line ---------------------------------------------------------------------------------------


def _rate_arg(text: str) -> float | str | None:
    if text == "none":
        return None
    return "recorded" if text == "recorded" else float(text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m drivers.tcp_link", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("serve", help="stream a log (CARMEN .clf, ROS bag)")
    s.add_argument("log")
    s.add_argument("--host", default="127.0.0.1")
    s.add_argument("--port", type=int, default=0)
    s.add_argument("--rate", type=_rate_arg, default=None, help="none, recorded, or a speed factor")
    s.add_argument("--no-wait", action="store_true", help="start streaming without waiting for a client")
    s.add_argument("--limit", type=int, default=None, help="stream only the first N records")
    c = sub.add_parser("listen", help="print the records a server sends")
    c.add_argument("host")
    c.add_argument("port", type=int)
    c.add_argument("-n", type=int, default=10)
    c.add_argument("--timeout", type=float, default=5.0)
    args = ap.parse_args(argv)
    if args.cmd == "serve":
        from itertools import islice

        from drivers.log_source import open_log

        try:
            reader = open_log(args.log)
        except (LogError, OSError) as err:  # a missing, unreadable or unknown log: one line
            print(f"{ap.prog}: error: {err}", file=sys.stderr)
            return 2
        source = reader if args.limit is None else islice(reader, args.limit)
        try:
            server = ScanServer(
                source,
                args.host,
                args.port,
                args.rate,
                wait_for_client=not args.no_wait,
                stream_id=default_stream_id(reader) + ("" if args.limit is None else f":first{args.limit}"),
            )
        except (OSError, ValueError) as err:  # port in use, a bad host or rate
            print(f"{ap.prog}: error: cannot serve on {args.host}:{args.port}: {err}", file=sys.stderr)
            return 2
        print(f"listening on {args.host}:{server.port}", flush=True)
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            server.stop()
        return 0
    try:
        with ScanClient(args.host, args.port) as client:
            for k, rec in enumerate(client.records(idle_timeout=args.timeout)):
                print(
                    f"{client.last_seq} t={rec.stamp_text or rec.timestamp} "
                    f"pose={np.round(rec.odom_pose, 4)} n={rec.scan.n} returns={int(rec.scan.valid.sum())}"
                )
                if k + 1 >= args.n:
                    break
    except (LinkError, ValueError) as err:  # a foreign server, a failed source, a bad port
        print(f"{ap.prog}: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
