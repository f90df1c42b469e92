"""A SeedLink 3 client (multi-station mode) as a live feed is run: the server's death or
silence noticed within seconds, reconnection with backoff, resumption after the last record.

Protocol (SeedLink 3.1): ``HELLO`` (two lines back), then per station ``STATION sta net``,
``SELECT LLCCC`` per selector and ``DATA [seq]`` (each answered ``OK``), then ``END``: the
server streams packets of an 8-byte header (``SL`` and the sequence number in six hex
digits; ``SLINFO`` and ``*`` or a space for INFO answers) and one 512-byte miniSEED record.
``END`` at a packet boundary ends the stream (a server that serves a time window).

Liveness. A connection closed by the server (EOF, a reset) is lost at once. A connection that
stays open and brings nothing for ``keepalive_s`` is asked ``INFO ID`` (SeedLink servers answer
INFO requests while they stream); if still nothing has come ``dead_after_s`` after the last
byte the server is taken as dead and the connection dropped. Either way ``last_error`` says
why (the node's ``/diagnostics`` ERROR) and the client reconnects with a growing delay
(``backoff_s`` doubling to at most ``max_backoff_s``, 1 s: a train cannot wait for a long
backoff) until the server listens again, asking each station for the records after the last
one it received.

``packets()`` yields an ObsPy trace per record, and ``None`` whenever ``poll_s`` passes
without one (the caller's sample clock goes on: blocks of a dead feed go out as gaps in time).
"""

from __future__ import annotations

import contextlib
import io
import socket
import threading
import time
from collections.abc import Iterator

from tstbi_ros.groundmotion.live import LiveStation

RECORD_BYTES = 512
HEADER_BYTES = 8


class SeedLinkProtocolError(Exception):
    """The server answered something SeedLink does not."""


class SeedLinkFeed:
    def __init__(
        self,
        server: str,
        stations: tuple[LiveStation, ...],
        *,
        keepalive_s: float = 1.0,
        dead_after_s: float = 2.0,
        backoff_s: float = 0.25,
        max_backoff_s: float = 1.0,
        poll_s: float = 0.05,
        connect_timeout_s: float = 2.0,
    ) -> None:
        host, _, port = server.rpartition(":")
        self.server = server
        self.address = (host, int(port))
        self.stations = stations
        self.keepalive_s = keepalive_s
        self.dead_after_s = dead_after_s
        self.backoff_s = backoff_s
        self.max_backoff_s = max_backoff_s
        self.poll_s = poll_s
        self.connect_timeout_s = connect_timeout_s
        self.last_error = ""
        self.ended_by_server = False
        self.connected = False
        self.counts = {"connections": 0, "lost": 0, "keepalives": 0, "records": 0}
        self._last_seq: dict[tuple[str, str], int] = {}
        self._sock: socket.socket | None = None
        self._stop = threading.Event()
        self._done = threading.Event()

    # -- connection -------------------------------------------------------------------------
    def _send(self, sock: socket.socket, line: str) -> None:
        sock.sendall(line.encode("ascii") + b"\r\n")

    def _read_line(self, sock: socket.socket, buf: bytearray) -> str:
        end = time.monotonic() + self.connect_timeout_s
        while b"\r\n" not in buf:
            if time.monotonic() > end:
                raise TimeoutError(f"no answer within {self.connect_timeout_s:g} s")
            chunk = sock.recv(4096)
            if not chunk:
                raise ConnectionError("closed by the server during the handshake")
            buf.extend(chunk)
        i = buf.index(b"\r\n")
        line = bytes(buf[:i]).decode("ascii", "replace")
        del buf[: i + 2]
        return line

    def _expect_ok(self, sock: socket.socket, buf: bytearray, what: str) -> None:
        answer = self._read_line(sock, buf)
        if answer.strip() != "OK":
            raise SeedLinkProtocolError(f"{what}: the server answered {answer.strip()!r}")

    def _connect(self) -> tuple[socket.socket, bytearray]:
        sock = socket.create_connection(self.address, timeout=self.connect_timeout_s)
        buf = bytearray()
        try:
            sock.settimeout(self.connect_timeout_s)
            self._send(sock, "HELLO")
            self._read_line(sock, buf)  # server id and version
            self._read_line(sock, buf)  # organisation
            for st in self.stations:
                self._send(sock, f"STATION {st.station} {st.network}")
                self._expect_ok(sock, buf, f"STATION {st.station} {st.network}")
                self._send(sock, f"SELECT {st.seedlink_selector}")
                self._expect_ok(sock, buf, f"SELECT {st.seedlink_selector}")
                seq = self._last_seq.get((st.network, st.station))
                data = "DATA" if seq is None else f"DATA {(seq + 1) % 0x1000000:06X}"
                self._send(sock, data)
                self._expect_ok(sock, buf, data)
            self._send(sock, "END")
            sock.settimeout(self.poll_s)
        except BaseException:
            sock.close()
            raise
        return sock, buf

    def _lost(self, why: str) -> None:
        self.last_error = f"SeedLink {self.server}: {why}"
        if self.connected:
            self.counts["lost"] += 1
        self.connected = False
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.close()

    # -- stream -----------------------------------------------------------------------------
    def packets(self) -> Iterator:
        """Records as ObsPy traces, ``None`` on each ``poll_s`` without one, until the server
        ends the stream or ``stop()``."""
        import obspy

        delay = self.backoff_s
        next_try = 0.0
        buf = bytearray()
        last_rx = time.monotonic()
        asked_at = -1.0
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if self._sock is None:
                    if now < next_try:
                        self._stop.wait(min(self.poll_s, next_try - now))
                        yield None
                        continue
                    try:
                        self._sock, buf = self._connect()
                    except (OSError, SeedLinkProtocolError) as exc:
                        self._lost(f"cannot connect ({exc}); again in {delay:g} s")
                        next_try = time.monotonic() + delay
                        delay = min(self.max_backoff_s, 2.0 * delay)
                        yield None
                        continue
                    self.counts["connections"] += 1
                    self.connected, self.last_error = True, ""
                    delay = self.backoff_s
                    last_rx, asked_at = time.monotonic(), -1.0
                sock = self._sock
                try:
                    chunk = sock.recv(65536)
                except TimeoutError:
                    chunk = None
                except OSError as exc:
                    if self._stop.is_set():
                        return
                    self._lost(f"connection lost ({exc})")
                    next_try = time.monotonic()
                    yield None
                    continue
                now = time.monotonic()
                if chunk == b"":
                    if self._stop.is_set():
                        return
                    self._lost("connection closed by the server")
                    next_try = now
                    yield None
                    continue
                if chunk is None:
                    silent = now - last_rx
                    if silent >= self.dead_after_s:
                        self._lost(f"nothing for {silent:.1f} s (no record, no answer to INFO ID)")
                        next_try = now
                    elif silent >= self.keepalive_s and asked_at < last_rx:
                        with contextlib.suppress(OSError):
                            self._send(sock, "INFO ID")
                            self.counts["keepalives"] += 1
                        asked_at = now
                    yield None
                    continue
                last_rx = now
                buf.extend(chunk)
                while True:
                    if buf.startswith(b"END"):  # (a packet header starts with SL)
                        self.ended_by_server = True
                        return
                    if buf[:5] == b"ERROR":  # an INFO it does not serve: alive all the same
                        if b"\r\n" not in buf:
                            break
                        del buf[: buf.index(b"\r\n") + 2]
                        continue
                    if len(buf) < HEADER_BYTES + RECORD_BYTES:
                        break
                    header = bytes(buf[:HEADER_BYTES])
                    record = bytes(buf[HEADER_BYTES : HEADER_BYTES + RECORD_BYTES])
                    del buf[: HEADER_BYTES + RECORD_BYTES]
                    if header.startswith(b"SLINFO"):
                        continue  # the answer to a keepalive
                    if not header.startswith(b"SL"):
                        self._lost(f"not a SeedLink packet header: {header!r}")
                        next_try = time.monotonic()
                        break
                    try:
                        trace = obspy.read(io.BytesIO(record), format="MSEED")[0]
                    except Exception as exc:  # obspy raises many kinds for a bad record
                        self.last_error = f"SeedLink {self.server}: unreadable record ({exc})"
                        continue
                    with contextlib.suppress(ValueError):
                        key = (trace.stats.network, trace.stats.station)
                        self._last_seq[key] = int(header[2:8], 16)
                    self.counts["records"] += 1
                    yield trace
        finally:
            self._done.set()

    def stop(self, wait_s: float = 5.0) -> None:
        """End ``packets()`` from another thread (a blocking read returns within
        ``poll_s``)."""
        self._stop.set()
        sock = self._sock
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
        self._done.wait(wait_s)

    def close(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                self._send(sock, "BYE")
            with contextlib.suppress(OSError):
                sock.close()
        self.connected = False
