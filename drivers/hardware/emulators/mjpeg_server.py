"""An mjpg_streamer stand-in on loopback, so the tactile camera driver can be tested and a
lab can dry-run without the Raspberry Pi cameras inside the rollers.

It speaks what mjpg_streamer's output_http plugin sends for `GET /?action=stream`: an
HTTP/1.0 response with `Content-Type: multipart/x-mixed-replace;boundary=boundarydonotcross`,
then for every new frame a part with `Content-Type: image/jpeg`, `Content-Length` and
`X-Timestamp: <seconds>.<microseconds>` (the input plugin's capture time; input_raspicam,
when asked to stamp frames, takes the Pi's `gettimeofday`), each part followed by
`\\r\\n--boundarydonotcross\\r\\n`. `GET /?action=snapshot` answers one JPEG; any other
path is a 404, as mjpg_streamer without a www folder does.

As in mjpg_streamer, one producer (the camera) publishes the newest JPEG and every client
connection waits for the next one. A client that reads slowly holds its connection back
through TCP: it gets what the socket buffers held, then the newest frame, never a growing
backlog.

Faults: `stall()` keeps the connections open and sends nothing (a hung camera or input
plugin); `drop_connections()` closes every client connection (mjpg_streamer killed, the
network gone).
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

BOUNDARY = "boundarydonotcross"
# mjpg_streamer's STD_HEADER, sent with every response.
_STD_HEADER = (
    "Connection: close\r\n"
    "Server: MJPG-Streamer/0.2\r\n"
    "Cache-Control: no-store, no-cache, must-revalidate, pre-check=0, post-check=0, max-age=0\r\n"
    "Pragma: no-cache\r\n"
    "Expires: Mon, 3 Jan 2000 12:34:56 GMT\r\n"
)
DEFAULT_JPEG_QUALITY = 85  # input_raspicam's default -quality
_REQUEST_TIMEOUT_S = 2.0
_POLL_S = 0.05

FrameSource = Callable[[float], "np.ndarray | None"]  # None: no new frame yet


def moving_pattern(width_px: int = 640, height_px: int = 480) -> FrameSource:
    """A synthetic gel-like image that changes every frame: a shaded background, a bright
    blob circling the centre and a dark bar sweeping across, as a function of time (s)."""
    y, x = np.mgrid[0:height_px, 0:width_px].astype(np.float32)
    base = np.stack(
        [
            90 + 60 * x / width_px,
            110 + 50 * y / height_px,
            140 - 40 * (x + y) / (width_px + height_px),
        ],
        axis=-1,
    ).astype(np.float32)
    radius = 0.12 * min(width_px, height_px)

    def frame(t_s: float) -> np.ndarray:
        cx = width_px / 2 + 0.3 * width_px * math.cos(2 * math.pi * 0.5 * t_s)
        cy = height_px / 2 + 0.3 * height_px * math.sin(2 * math.pi * 0.5 * t_s)
        blob = np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * radius**2))
        bar_x = (0.25 * width_px * t_s) % width_px
        bar = np.abs(x - bar_x) < 6
        image = base + 100 * blob[..., None]
        image[bar] *= 0.4
        return np.clip(image, 0, 255).astype(np.uint8)

    return frame


@dataclass(frozen=True)
class PublishedFrame:
    """A frame the emulated camera published: what a client may receive."""

    sequence: int
    x_timestamp_s: float  # the value sent in X-Timestamp
    jpeg: bytes


class _Client:
    def __init__(self, sock: socket.socket, address: tuple[str, int]):
        self.sock = sock
        self.address = address
        self.thread: threading.Thread | None = None
        self.dropped = False


class MJPEGServer:
    """An emulated mjpg_streamer (input plugin + output_http) on a loopback address.

    `frame_source(t_s)` gives the RGB uint8 image at `t_s` seconds since `start()`, or None
    when it has no new frame (nothing is published then); it is called at `rate_hz` on the
    server's own thread. Use as a context manager, or call
    `start()` and `stop()`; after `stop()` no thread or socket of it is left.
    """

    def __init__(
        self,
        frame_source: FrameSource | None = None,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        rate_hz: float = 30.0,
        jpeg_quality: int = DEFAULT_JPEG_QUALITY,
        send_timestamps: bool = True,
        timestamp_clock: Callable[[], float] = time.time,
    ):
        """`send_timestamps=False` leaves X-Timestamp out (other MJPEG servers); a
        `timestamp_clock` returning a constant (e.g. 0.0) sends a stamp that never
        advances, as an input plugin does that was not asked to stamp its frames."""
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        if not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be in 1..100, got {jpeg_quality}")
        self.frame_source = frame_source or moving_pattern()
        self.host = host
        self.rate_hz = rate_hz
        self.jpeg_quality = jpeg_quality
        self.send_timestamps = send_timestamps
        self.timestamp_clock = timestamp_clock
        self._requested_port = port
        self._listener: socket.socket | None = None
        self._threads: list[threading.Thread] = []
        self._clients: list[_Client] = []
        self._stop = threading.Event()
        self._stalled = threading.Event()
        self._new_frame = threading.Condition()
        self._frame: PublishedFrame | None = None
        self._source_error: BaseException | None = None
        self.frames_published = 0
        self.parts_sent = 0
        self.connections_accepted = 0

    # -- lifecycle ---------------------------------------------------------------------

    def __enter__(self) -> MJPEGServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        if self._listener is not None:
            raise RuntimeError("the MJPEG server is already running")
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            listener.bind((self.host, self._requested_port))
            listener.listen(8)
            listener.settimeout(_POLL_S)
        except OSError:
            listener.close()
            raise
        self._listener = listener
        self._stop.clear()
        self._start_thread(self._produce, "mjpeg-camera")
        self._start_thread(self._accept, "mjpeg-accept")

    def stop(self) -> None:
        """Stop producing, close every connection and the listening socket, join threads."""
        self._stop.set()
        with self._new_frame:
            self._new_frame.notify_all()
        self.drop_connections()
        for thread in self._threads:
            thread.join(timeout=5.0)
        self._threads.clear()
        if self._listener is not None:
            self._listener.close()
            self._listener = None

    # -- where it is ---------------------------------------------------------------------

    @property
    def port(self) -> int:
        if self._listener is None:
            raise RuntimeError("the MJPEG server is not running: call start() first")
        return self._listener.getsockname()[1]

    @property
    def url(self) -> str:
        """The stream's URL, as a hardware file would name it."""
        return f"http://{self.host}:{self.port}/?action=stream"

    @property
    def snapshot_url(self) -> str:
        return f"http://{self.host}:{self.port}/?action=snapshot"

    # -- faults --------------------------------------------------------------------------

    def stall(self) -> None:
        """Stop publishing frames; connections stay open and silent."""
        self._stalled.set()

    def resume(self) -> None:
        self._stalled.clear()

    def drop_connections(self) -> None:
        """Close every client connection now; new connections are still accepted."""
        with self._new_frame:
            clients = list(self._clients)
            for client in clients:
                client.dropped = True
            self._new_frame.notify_all()
        for client in clients:
            try:
                client.sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass  # already closed by the peer

    # -- what it did ---------------------------------------------------------------------

    @property
    def latest_frame(self) -> PublishedFrame | None:
        return self._frame

    @property
    def client_count(self) -> int:
        with self._new_frame:
            return len(self._clients)

    @property
    def source_error(self) -> BaseException | None:
        """The exception `frame_source` raised, if it did (the camera then stops)."""
        return self._source_error

    # -- threads -------------------------------------------------------------------------

    def _start_thread(self, target: Callable[..., None], name: str, *args: object) -> None:
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        self._threads.append(thread)
        thread.start()

    def _produce(self) -> None:
        period_s = 1.0 / self.rate_hz
        start = time.monotonic()
        index = 0
        while not self._stop.is_set():
            due = start + index * period_s
            delay = due - time.monotonic()
            if delay > 0 and self._stop.wait(delay):
                return
            index += 1
            if time.monotonic() - due > period_s:  # fell behind: skip, as a camera drops
                index = math.floor((time.monotonic() - start) / period_s) + 1
            if self._stalled.is_set():
                continue
            try:
                image = self.frame_source(due - start)
                if image is None:  # the source has no new frame yet
                    continue
                jpeg = self._encode(image)
            except Exception as error:  # the camera dies; clients see a stall
                self._source_error = error
                return
            stamp = self.timestamp_clock() if self.send_timestamps else 0.0
            with self._new_frame:
                self._frame = PublishedFrame(self.frames_published, stamp, jpeg)
                self.frames_published += 1
                self._new_frame.notify_all()

    def _encode(self, image: np.ndarray) -> bytes:
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(
                f"frame_source must return an H x W x 3 uint8 RGB image, got "
                f"{image.dtype} {image.shape}"
            )
        bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        ok, buffer = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise RuntimeError("cv2.imencode failed to encode a frame")
        return buffer.tobytes()

    def _accept(self) -> None:
        assert self._listener is not None
        listener = self._listener
        while not self._stop.is_set():
            try:
                sock, address = listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            sock.settimeout(None)
            client = _Client(sock, address)
            with self._new_frame:
                if self._stop.is_set():
                    sock.close()
                    return
                self._clients.append(client)
                self.connections_accepted += 1
                client.thread = threading.Thread(
                    target=self._serve,
                    args=(client,),
                    name=f"mjpeg-client-{address[1]}",
                    daemon=True,
                )
                self._threads.append(client.thread)
                client.thread.start()

    def _serve(self, client: _Client) -> None:
        try:
            path = self._read_request(client.sock)
            if path is None:
                return
            if path.startswith("/?action=stream"):
                self._send_stream(client)
            elif path.startswith("/?action=snapshot"):
                self._send_snapshot(client)
            else:
                client.sock.sendall(
                    (
                        "HTTP/1.0 404 Not Found\r\nContent-type: text/plain\r\n"
                        + _STD_HEADER
                        + "\r\n404: Not Found!\r\n"
                    ).encode()
                )
        except OSError:
            pass  # the client went away or the connection was dropped
        finally:
            with self._new_frame:
                if client in self._clients:
                    self._clients.remove(client)
            client.sock.close()

    def _read_request(self, sock: socket.socket) -> str | None:
        """The request's path, or None if the client sent no complete request in time."""
        sock.settimeout(_REQUEST_TIMEOUT_S)
        data = b""
        try:
            while b"\r\n\r\n" not in data and b"\n\n" not in data:
                chunk = sock.recv(4096)
                if not chunk or len(data) > 16384:
                    return None
                data += chunk
        except TimeoutError:
            return None
        sock.settimeout(None)
        words = data.split(b"\r\n", 1)[0].split()
        if len(words) < 2 or words[0] != b"GET":
            return ""
        return words[1].decode("latin-1")

    def _next_frame(self, client: _Client, after: int) -> PublishedFrame | None:
        """Wait for a frame newer than sequence `after` (None: the connection is over)."""
        with self._new_frame:
            while True:
                if self._stop.is_set() or client.dropped:
                    return None
                frame = self._frame
                if frame is not None and frame.sequence > after:
                    return frame
                self._new_frame.wait(_POLL_S)

    def _send_stream(self, client: _Client) -> None:
        header = (
            "HTTP/1.0 200 OK\r\n"
            + _STD_HEADER
            + f"Content-Type: multipart/x-mixed-replace;boundary={BOUNDARY}\r\n"
            + f"\r\n--{BOUNDARY}\r\n"
        )
        client.sock.sendall(header.encode())
        last = self._frame.sequence if self._frame is not None else -1
        while True:
            frame = self._next_frame(client, last)
            if frame is None:
                return
            last = frame.sequence
            client.sock.sendall(self._part(frame))
            self.parts_sent += 1

    def _timestamp_header(self, frame: PublishedFrame) -> str:
        """mjpg_streamer's `X-Timestamp: %d.%06d` (a timeval), or nothing if not sent."""
        if not self.send_timestamps:
            return ""
        micros_total = round(frame.x_timestamp_s * 1e6)
        return f"X-Timestamp: {micros_total // 1_000_000}.{micros_total % 1_000_000:06d}\r\n"

    def _part(self, frame: PublishedFrame) -> bytes:
        head = (
            "Content-Type: image/jpeg\r\n"
            f"Content-Length: {len(frame.jpeg)}\r\n" + self._timestamp_header(frame) + "\r\n"
        )
        return head.encode() + frame.jpeg + f"\r\n--{BOUNDARY}\r\n".encode()

    def _send_snapshot(self, client: _Client) -> None:
        frame = self._next_frame(client, self._frame.sequence if self._frame else -1)
        if frame is None:
            return
        head = (
            "HTTP/1.0 200 OK\r\n"
            + _STD_HEADER
            + "Content-type: image/jpeg\r\n"
            + self._timestamp_header(frame)
            + "\r\n"
        )
        client.sock.sendall(head.encode() + frame.jpeg)
