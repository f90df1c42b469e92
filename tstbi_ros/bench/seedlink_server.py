"""A small SeedLink server (protocol 3.1, multi-station mode) on loopback, for the tests and
``tstbi bench --live``.

It serves the 512-byte miniSEED records of ObsPy streams as a data centre would: each
record when its last sample exists (real time, scaled by ``rate``, from ``epoch``: a server
started again with the same epoch goes on with the same timeline), interleaved over the
channels in time order, then END. :func:`datalogger_records` cuts them as a datalogger does
(Steim-2, as many samples as a record holds: ~100-130 at 100 Hz, so channels are out of
step); :func:`records_of` in fixed sizes. Commands: HELLO, STATION, SELECT, DATA [seq],
FETCH, TIME (accepted), END (start streaming), BYE; INFO while streaming is answered with one
INFO packet (a client's keepalive); anything else ERROR. ``skip`` leaves records out (by index
in the time-ordered list); ``kill()`` drops every connection and stops listening, as a killed
process does; ``pause()`` / ``resume()`` keep the connections open and send and answer
nothing meanwhile, as a stopped process does.
"""

from __future__ import annotations

import contextlib
import fnmatch
import io
import select
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

HELLO = b"SeedLink v3.1 (2026.349) tstbi_ros test server\r\ntstbi_ros tests\r\n"
RECORD_BYTES = 512


@dataclass(frozen=True)
class Record:
    due_s: float  # when its last sample exists, from the first sample of the feed
    network: str
    station: str
    location: str
    channel: str
    data: bytes  # 512 bytes
    samples: int  # how many it holds


def _restamped(stream, start):
    if start is None:
        return stream
    import obspy

    stream = stream.copy()
    t0 = min(tr.stats.starttime for tr in stream)
    for tr in stream:
        tr.stats.starttime = obspy.UTCDateTime(start) + (tr.stats.starttime - t0)
    return stream


def records_of(stream, samples_per_record: int = 40, start=None) -> list[Record]:
    """Every trace of ``stream`` cut into records of ``samples_per_record`` samples (one
    512-byte record each), in the order a real-time server would send them; ``start``
    (a time) re-stamps the stream to begin then."""
    import obspy

    stream = _restamped(stream, start)
    t0 = min(tr.stats.starttime for tr in stream)
    out = []
    for tr in stream:
        encoding = {np.dtype(np.float32): "FLOAT32", np.dtype(np.float64): "FLOAT64"}.get(
            tr.data.dtype, "STEIM2"
        )
        for i in range(0, tr.stats.npts, samples_per_record):
            chunk = tr.copy()
            chunk.data = tr.data[i : i + samples_per_record].copy()
            chunk.stats.starttime = tr.stats.starttime + i * tr.stats.delta
            buf = io.BytesIO()
            obspy.Stream([chunk]).write(buf, format="MSEED", reclen=512, encoding=encoding)
            data = buf.getvalue()
            assert len(data) == RECORD_BYTES, f"{tr.id}: {len(data)} bytes for one record"
            end = chunk.stats.starttime + chunk.stats.npts * chunk.stats.delta
            s = tr.stats
            out.append(
                Record(
                    end - t0, s.network, s.station, s.location, s.channel, data, chunk.stats.npts
                )
            )
    out.sort(key=lambda r: (r.due_s, r.station, r.channel))
    return out


def datalogger_records(stream, start=None) -> list[Record]:
    """Every trace of ``stream`` (integer counts) written as a datalogger writes it: Steim-2
    records of 512 bytes, each as full as the compression allows, in time order of their last
    sample."""
    import obspy

    stream = _restamped(stream, start)
    t0 = min(tr.stats.starttime for tr in stream)
    out = []
    for tr in stream:
        if tr.data.dtype.kind != "i":
            raise ValueError(f"{tr.id}: Steim-2 needs integer counts, not {tr.data.dtype}")
        one = tr.copy()
        one.data = one.data.astype(np.int32)
        buf = io.BytesIO()
        obspy.Stream([one]).write(buf, format="MSEED", reclen=RECORD_BYTES, encoding="STEIM2")
        blob = buf.getvalue()
        for i in range(0, len(blob), RECORD_BYTES):
            data = blob[i : i + RECORD_BYTES]
            rec = obspy.read(io.BytesIO(data), format="MSEED")[0]
            end = rec.stats.starttime + rec.stats.npts * rec.stats.delta
            s = tr.stats
            out.append(
                Record(end - t0, s.network, s.station, s.location, s.channel, data, rec.stats.npts)
            )
    out.sort(key=lambda r: (r.due_s, r.station, r.channel))
    return out


def _selected(rec: Record, selectors: list[str]) -> bool:
    if not selectors:
        return True
    for sel in selectors:
        loc, cha = (sel[:2], sel[2:]) if len(sel) == 5 else ("??", sel)
        if fnmatch.fnmatchcase(rec.location or "  ", loc.replace(" ", "?")) and (
            fnmatch.fnmatchcase(rec.channel, cha)
        ):
            return True
    return False


def _info_packet() -> bytes:
    """One INFO answer: the SLINFO header (last packet of the answer) and 512 bytes."""
    return b"SLINFO  " + b"\0" * RECORD_BYTES


class SeedLinkServer:
    def __init__(
        self,
        records: list[Record],
        *,
        rate: float = 1.0,
        skip: frozenset[int] = frozenset(),
        port: int = 0,
        epoch: float | None = None,
    ) -> None:
        self.records = records
        self.rate = rate
        self.skip = skip
        self.epoch = epoch  # monotonic time of the feed's start; None: the first END
        self.sent = 0
        self.connections = 0
        self.infos = 0
        self._stop = threading.Event()
        self._paused = threading.Event()
        self._conns: list[socket.socket] = []
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind(("127.0.0.1", port))
        self._sock.listen(4)
        self._sock.settimeout(0.2)
        self.port = self._sock.getsockname()[1]
        self.address = f"127.0.0.1:{self.port}"
        self._thread = threading.Thread(target=self._accept, daemon=True)

    def __enter__(self) -> SeedLinkServer:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._sock.close()

    def kill(self) -> None:
        """As a SIGKILL of the server process: every connection closed, no more listening."""
        self._stop.set()
        for conn in list(self._conns):
            try:
                conn.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\1\0\0\0\0\0\0\0")
                conn.close()  # (linger 0: a reset, as the kernel sends for a dead process)
            except OSError:
                pass
        self._thread.join(timeout=5)
        self._sock.close()

    def pause(self) -> None:
        """As a SIGSTOP: connections stay open, nothing is sent or answered."""
        self._paused.set()

    def resume(self) -> None:
        self._paused.clear()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (TimeoutError, OSError):
                continue
            self.connections += 1
            self._conns.append(conn)
            threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    def _serve(self, conn: socket.socket) -> None:
        conn.settimeout(0.2)
        buf = b""
        stations: dict[tuple[str, str], list[str]] = {}
        current: tuple[str, str] | None = None
        try:
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(1024)
                except TimeoutError:
                    continue
                if not chunk:
                    return
                buf += chunk
                while b"\r" in buf:
                    line, buf = buf.split(b"\r", 1)
                    words = line.strip().decode("ascii", "replace").split()
                    buf = buf.lstrip(b"\n")
                    if not words:
                        continue
                    verb = words[0].upper()
                    if verb == "HELLO":
                        conn.sendall(HELLO)
                    elif verb == "STATION" and len(words) >= 3:
                        current = (words[2], words[1])
                        stations[current] = []
                        conn.sendall(b"OK\r\n")
                    elif verb == "SELECT" and current is not None and len(words) == 2:
                        stations[current].append(words[1])
                        conn.sendall(b"OK\r\n")
                    elif verb in ("DATA", "FETCH", "TIME"):
                        conn.sendall(b"OK\r\n")
                    elif verb == "END":
                        self._stream(conn, stations)
                        return
                    elif verb == "BYE":
                        return
                    else:
                        conn.sendall(b"ERROR\r\n")
        except OSError:
            return
        finally:
            if conn in self._conns:
                self._conns.remove(conn)
            with contextlib.suppress(OSError):
                conn.close()

    def _answer_info(self, conn: socket.socket, pending: bytearray) -> None:
        """Answer the INFO requests a client sent while it streams (its keepalive)."""
        while select.select([conn], [], [], 0)[0]:
            chunk = conn.recv(1024)
            if not chunk:
                raise ConnectionError("client closed")
            pending.extend(chunk)
        while b"\r" in pending:
            i = pending.index(b"\r")
            words = bytes(pending[:i]).strip().decode("ascii", "replace").split()
            del pending[: i + 1]
            if words and words[0].upper() == "INFO":
                conn.sendall(_info_packet())
                self.infos += 1

    def _stream(self, conn: socket.socket, stations: dict[tuple[str, str], list[str]]) -> None:
        if self.epoch is None:
            self.epoch = time.monotonic()
        t0 = self.epoch
        seq = 0
        pending = bytearray()
        for i, rec in enumerate(self.records):
            key = (rec.network, rec.station)
            if key not in stations or not _selected(rec, stations[key]) or i in self.skip:
                continue
            due = t0 + rec.due_s / self.rate
            if due < time.monotonic() - 1.0 / self.rate:
                continue  # a record of a time this server was not there to send
            while True:
                wait = due - time.monotonic()
                while self._paused.is_set() and not self._stop.is_set():
                    self._stop.wait(0.05)
                if self._stop.is_set():
                    return
                self._answer_info(conn, pending)
                if wait <= 0:
                    break
                self._stop.wait(min(wait, 0.05))
            conn.sendall(b"SL%06X" % seq + rec.data)
            seq += 1
            self.sent += 1
        conn.sendall(b"END")
        conn.settimeout(5.0)
        while conn.recv(1024):  # until the client closes
            pass
