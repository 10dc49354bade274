"""A finger's motor board on a pty or a loopback socket, so the motor-board driver runs its
real pyserial code paths with no hand attached (tests, and a lab's dry run).

It speaks docs/hardware.md's "Motor board protocol" through the shared
`motor_board_protocol` module: the board logic (`EmulatedBoard`: the messages, the
watchdog, a simple motor model) is separate from the transport (`MotorBoardEmulator`: a
background thread serving a pty, or 127.0.0.x TCP for `socket://` URLs). Motor 0 is the
pivot (position controlled, clamped at its limit), motor 1 the roller (its velocity
integrated); any further motor behaves like the roller.

Faults can be set while it runs: `stop_answering()`, `corrupt_replies()`,
`wrong_sequence()`, `duplicate_replies()`, `set_motor_error()`, `restart_board()` (a
power dip) and `unplug()` (the pty or the socket closed).
"""

from __future__ import annotations

import math
import os
import select
import socket
import threading
import time
import tty
from collections.abc import Sequence
from dataclasses import dataclass, field

from trrg_bt.drivers.hardware.motor_board_protocol import (
    PROTOCOL_VERSION,
    BadFrame,
    BoardFlag,
    BoardInfo,
    BoardState,
    ErrorCode,
    ErrorReply,
    Frame,
    FrameParser,
    MessageType,
    MotorError,
    MotorMode,
    MotorState,
    MotorTarget,
    ProtocolError,
    decode_set_mode,
    decode_set_targets,
    encode_error,
    encode_frame,
    encode_ping_reply,
    encode_state,
)
from trrg_bt.hand_model.limits import MAX_ROLLER_SPEED_RAD_S, PIVOT_LIMIT_RAD
from trrg_bt.hand_model.linkages import ROLLER_GEAR_RATIO

DEFAULT_WATCHDOG_S = 0.1  # the board's period from power-on until a SET_MODE sets one
_POLL_S = 0.002  # how often the thread wakes with no traffic: model and watchdog resolution
_FRAME_GAP_S = 0.005  # an incomplete frame this long idle is given up (resync)
_NO_LOAD_CURRENT_A = 0.02  # the motor model's friction current while turning
_CURRENT_PER_RAD_S_A = 2e-5  # and its speed-proportional part


@dataclass
class EmulatedMotor:
    """One micro DC motor and its controller, at the motor shaft.

    Position mode: the shaft moves towards its target at up to `max_speed_rad_s`. Velocity
    mode: the target velocity (clamped to the max speed) is integrated. A `limit_rad`
    clamps both the target and the shaft (the pivot's stops). Off or in error: it stops.
    """

    max_speed_rad_s: float
    limit_rad: float | None = None
    mode: MotorMode = MotorMode.OFF
    errors: MotorError = MotorError.NONE
    persistent_errors: MotorError = MotorError.NONE  # what CLEAR_ERRORS cannot clear
    target: MotorTarget = field(default_factory=MotorTarget)
    position_rad: float = 0.0
    velocity_rad_s: float = 0.0
    # When a target of no speed last replaced a moving one (time.monotonic): the motor stops
    # then, so a test can time a commanded stop that it can only look at later (another
    # thread of its process holding the GIL).
    stop_commanded_at_s: float | None = None

    def hold(self) -> None:
        """Velocity 0, position held where the shaft is."""
        self.target = MotorTarget(self.position_rad, 0.0)

    def set_target(self, target: MotorTarget) -> None:
        self.target = MotorTarget(self._clamp(target.position_rad), target.velocity_rad_s)

    def advance(self, dt_s: float) -> None:
        if dt_s <= 0:
            return
        if self.mode == MotorMode.OFF or self.errors:
            self.velocity_rad_s = 0.0
            return
        reach = self.max_speed_rad_s * dt_s
        if self.mode == MotorMode.POSITION:
            goal = self.target.position_rad
        else:
            speed = max(
                -self.max_speed_rad_s, min(self.max_speed_rad_s, self.target.velocity_rad_s)
            )
            goal = self._clamp(self.position_rad + speed * dt_s)
        step = max(-reach, min(reach, goal - self.position_rad))
        self.position_rad += step
        self.velocity_rad_s = step / dt_s

    def current_a(self) -> float:
        v = self.velocity_rad_s
        return 0.0 if v == 0 else math.copysign(_NO_LOAD_CURRENT_A, v) + _CURRENT_PER_RAD_S_A * v

    def state(self) -> MotorState:
        return MotorState(
            self.mode, self.errors, self.position_rad, self.velocity_rad_s, self.current_a()
        )

    def _clamp(self, position_rad: float) -> float:
        if self.limit_rad is None:
            return position_rad
        return max(-self.limit_rad, min(self.limit_rad, position_rad))


class EmulatedBoard:
    """The board's firmware: answers each frame, runs the watchdog and the motors.

    No I/O and no clock of its own: the transport passes the time in, so the logic can be
    driven step by step. Valid SET_MODE, SET_TARGETS and CLEAR_ERRORS feed the watchdog
    (PING and GET_STATE do not); while tripped, targets are ignored until CLEAR_ERRORS.
    """

    def __init__(
        self,
        motors: Sequence[EmulatedMotor],
        *,
        board_id: int = 1,
        firmware_version: tuple[int, int, int] = (1, 0, 0),
        protocol_version: int = PROTOCOL_VERSION,
        now_s: float = 0.0,
    ):
        self.motors = list(motors)
        self.info = BoardInfo(protocol_version, board_id, firmware_version, len(self.motors))
        self.flags = BoardFlag.RESTARTED
        self.watchdog_s = DEFAULT_WATCHDOG_S
        self.frames_handled = 0
        self.bad_frames = 0
        self._last_command_s = now_s
        self._advanced_to_s = now_s

    @property
    def watchdog_tripped(self) -> bool:
        return bool(self.flags & BoardFlag.WATCHDOG_TRIPPED)

    def state(self) -> BoardState:
        return BoardState(self.flags, tuple(m.state() for m in self.motors))

    def advance(self, now_s: float) -> None:
        """Run the motors up to `now_s`, tripping the watchdog on the way if it is due."""
        armed = any(m.mode != MotorMode.OFF for m in self.motors) and not self.watchdog_tripped
        trip_at = self._last_command_s + self.watchdog_s
        if armed and now_s > trip_at:
            self._run_motors(max(trip_at, self._advanced_to_s))
            self.flags |= BoardFlag.WATCHDOG_TRIPPED
            for motor in self.motors:
                motor.hold()
        self._run_motors(now_s)

    def handle(self, event: Frame | BadFrame, now_s: float) -> Frame:
        """The reply to one received frame (every frame gets exactly one)."""
        self.advance(now_s)
        if isinstance(event, BadFrame):
            self.bad_frames += 1
            return self._error(event.seq, ErrorCode.BAD_FRAME, event.message_type)
        self.frames_handled += 1
        kind, payload = event.message_type, event.payload
        try:
            if kind == MessageType.PING:
                self._expect_empty(payload)
                return Frame(event.seq, MessageType.PING_REPLY, encode_ping_reply(self.info))
            if kind == MessageType.SET_MODE:
                self._set_mode(payload, now_s)
            elif kind == MessageType.SET_TARGETS:
                self._set_targets(payload, now_s)
            elif kind == MessageType.GET_STATE:
                self._expect_empty(payload)
            elif kind == MessageType.CLEAR_ERRORS:
                self._expect_empty(payload)
                self._clear_errors(now_s)
            else:
                return self._error(event.seq, ErrorCode.UNKNOWN_MESSAGE, kind)
        except ProtocolError:
            return self._error(event.seq, ErrorCode.BAD_PAYLOAD, kind)
        return Frame(event.seq, MessageType.STATE, encode_state(self.state()))

    def set_motor_error(self, motor: int, errors: MotorError, persistent: bool = False) -> None:
        """The motor trips on `errors`: it is switched off, as the firmware does."""
        target = self.motors[motor]
        target.errors |= errors
        if persistent:
            target.persistent_errors |= errors
        target.mode = MotorMode.OFF
        target.hold()

    def restart(self, now_s: float) -> None:
        """A reset (a power dip): motors off, the power-on flag up, default watchdog."""
        self.advance(now_s)
        for motor in self.motors:
            motor.mode = MotorMode.OFF
            motor.errors = motor.persistent_errors
            motor.velocity_rad_s = 0.0
            motor.hold()
        self.flags = BoardFlag.RESTARTED
        self.watchdog_s = DEFAULT_WATCHDOG_S
        self._last_command_s = now_s

    def _set_mode(self, payload: bytes, now_s: float) -> None:
        request = decode_set_mode(payload)
        if len(request.modes) != len(self.motors):
            raise ProtocolError(f"{len(request.modes)} modes for {len(self.motors)} motors")
        self.watchdog_s = request.watchdog_s
        for motor, mode in zip(self.motors, request.modes, strict=True):
            motor.mode = MotorMode.OFF if motor.errors else mode
            motor.hold()
        self._last_command_s = now_s

    def _set_targets(self, payload: bytes, now_s: float) -> None:
        targets = decode_set_targets(payload)
        if len(targets) != len(self.motors):
            raise ProtocolError(f"{len(targets)} targets for {len(self.motors)} motors")
        self._last_command_s = now_s
        if self.watchdog_tripped:
            return
        for motor, target in zip(self.motors, targets, strict=True):
            if target.velocity_rad_s == 0.0 and motor.target.velocity_rad_s != 0.0:
                motor.stop_commanded_at_s = now_s
            motor.set_target(target)

    def _clear_errors(self, now_s: float) -> None:
        self.flags = BoardFlag.NONE
        for motor in self.motors:
            motor.errors = motor.persistent_errors
        self._last_command_s = now_s

    def _run_motors(self, until_s: float) -> None:
        dt_s = until_s - self._advanced_to_s
        if dt_s > 0:
            for motor in self.motors:
                motor.advance(dt_s)
            self._advanced_to_s = until_s

    @staticmethod
    def _expect_empty(payload: bytes) -> None:
        if payload:
            raise ProtocolError(f"expected no payload, got {len(payload)} bytes")

    @staticmethod
    def _error(seq: int, code: ErrorCode, request_type: int) -> Frame:
        return Frame(seq, MessageType.ERROR, encode_error(ErrorReply(code, request_type)))


def finger_motors(
    motor_count: int = 2,
    *,
    pivot_limit_rad: float = PIVOT_LIMIT_RAD,
    pivot_max_speed_rad_s: float = 3.0,
    roller_max_speed_rad_s: float = MAX_ROLLER_SPEED_RAD_S * ROLLER_GEAR_RATIO,
) -> list[EmulatedMotor]:
    """A finger board's motors: the pivot (its stops at +-`pivot_limit_rad`), then the
    roller (3310 rad/s at the motor is 10 rad/s at the roller); extra ones like the roller."""
    motors = [EmulatedMotor(pivot_max_speed_rad_s, pivot_limit_rad)]
    motors += [EmulatedMotor(roller_max_speed_rad_s) for _ in range(motor_count - 1)]
    return motors[:motor_count]


class MotorBoardEmulator:
    """A finger's motor board served on a pty (default) or on `tcp_host` (a 127.0.0.x
    address: the board is then at `socket://host:port`), from a background thread.

    Use as a context manager, or `start()` and `stop()`; `port` is what the driver opens.
    """

    def __init__(
        self,
        board_id: int = 1,
        *,
        motor_count: int = 2,
        firmware_version: tuple[int, int, int] = (1, 0, 0),
        protocol_version: int = PROTOCOL_VERSION,
        pivot_limit_rad: float = PIVOT_LIMIT_RAD,
        pivot_max_speed_rad_s: float = 3.0,
        roller_max_speed_rad_s: float = MAX_ROLLER_SPEED_RAD_S * ROLLER_GEAR_RATIO,
        tcp_host: str | None = None,
        motors: Sequence[EmulatedMotor] | None = None,
    ):
        """`motors` replaces the board's own motor models (and `motor_count` and the speed
        and limit settings), e.g. with motors whose shafts are joints of a simulated world."""
        if motors is None:
            motors = finger_motors(
                motor_count,
                pivot_limit_rad=pivot_limit_rad,
                pivot_max_speed_rad_s=pivot_max_speed_rad_s,
                roller_max_speed_rad_s=roller_max_speed_rad_s,
            )
        self.board = EmulatedBoard(
            motors,
            board_id=board_id,
            firmware_version=firmware_version,
            protocol_version=protocol_version,
            now_s=time.monotonic(),
        )
        self._tcp_host = tcp_host
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._unplug_requested = threading.Event()
        self._unplugged = threading.Event()
        self._thread: threading.Thread | None = None
        self._thread_error: BaseException | None = None
        self._parser = FrameParser()
        self._port: str | None = None
        # pty transport
        self._master_fd: int | None = None
        self._slave_fd: int | None = None
        # tcp transport
        self._listener: socket.socket | None = None
        self._client: socket.socket | None = None
        # faults
        self._silent = False
        self._corrupt = 0
        self._wrong_sequence = 0
        self._duplicate = 0
        self.replies_sent = 0

    @property
    def port(self) -> str:
        """The pty's path, or `socket://127.0.0.x:port`."""
        if self._port is None:
            raise RuntimeError("the motor board emulator is not started")
        return self._port

    def start(self) -> MotorBoardEmulator:
        if self._thread is not None:
            raise RuntimeError("the motor board emulator is already started")
        try:
            if self._tcp_host is None:
                self._master_fd, self._slave_fd = os.openpty()
                tty.setraw(self._slave_fd)  # no echo, no line editing: a plain byte pipe
                os.set_blocking(self._master_fd, False)
                self._port = os.ttyname(self._slave_fd)
            else:
                self._listener = socket.create_server((self._tcp_host, 0))
                self._listener.setblocking(False)
                host, port = self._listener.getsockname()[:2]
                self._port = f"socket://{host}:{port}"
            self._thread = threading.Thread(
                target=self._serve, name=f"motor-board-emulator-{self.board.info.board_id}"
            )
            self._thread.daemon = True
            self._thread.start()
        except BaseException:
            self._close_transport()
            raise
        return self

    def stop(self) -> None:
        """Stop the thread and close every fd and socket; safe to call twice."""
        self._stopping.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self._close_transport()
        error, self._thread_error = self._thread_error, None
        if error is not None:
            raise RuntimeError(f"the motor board emulator's thread failed: {error!r}") from error

    def __enter__(self) -> MotorBoardEmulator:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    # --- what tests look at ------------------------------------------------------------

    def state(self) -> BoardState:
        """The board's state now (the motor model's true values, unquantised)."""
        with self._lock:
            self.board.advance(time.monotonic())
            return self.board.state()

    @property
    def watchdog_tripped(self) -> bool:
        with self._lock:
            self.board.advance(time.monotonic())
            return self.board.watchdog_tripped

    # --- faults, settable while running ------------------------------------------------

    def stop_answering(self, silent: bool = True) -> None:
        """Keep receiving and obeying commands but send no reply (a broken TX line)."""
        with self._lock:
            self._silent = silent

    def corrupt_replies(self, count: int = 1) -> None:
        """Flip a bit in the next `count` replies' payloads, so their CRC fails."""
        with self._lock:
            self._corrupt = count

    def wrong_sequence(self, count: int = 1) -> None:
        """Echo the previous sequence number in the next `count` replies."""
        with self._lock:
            self._wrong_sequence = count

    def duplicate_replies(self, count: int = 1) -> None:
        """Send each of the next `count` replies twice."""
        with self._lock:
            self._duplicate = count

    def set_motor_error(self, motor: int, errors: MotorError, persistent: bool = False) -> None:
        """Raise error flags on a motor (it switches off); `persistent` ones survive
        CLEAR_ERRORS (a broken encoder wire)."""
        with self._lock:
            self.board.advance(time.monotonic())
            self.board.set_motor_error(motor, errors, persistent)

    def restart_board(self) -> None:
        """The board resets (a power dip): motors off, the RESTARTED flag up."""
        with self._lock:
            self.board.restart(time.monotonic())

    def unplug(self, timeout_s: float = 1.0) -> None:
        """Close the pty (or the socket and its listener), as pulling the USB cable does;
        returns once it is closed."""
        self._unplug_requested.set()
        if self._thread is not None and not self._unplugged.wait(timeout_s):
            raise RuntimeError("the motor board emulator did not unplug")

    # --- the thread ----------------------------------------------------------------------

    def _serve(self) -> None:
        try:
            self._serve_until_stopped()
        except BaseException as error:  # surfaced by stop(): a dead board must not pass
            self._thread_error = error

    def _serve_until_stopped(self) -> None:
        last_rx_s = time.monotonic()
        while not self._stopping.is_set():
            if self._unplug_requested.is_set():
                self._close_transport()
                self._unplugged.set()
                self._stopping.wait(_POLL_S * 10)
                continue
            data = self._receive()
            now_s = time.monotonic()
            with self._lock:
                if data:
                    last_rx_s = now_s
                    events = self._parser.feed(data)
                elif self._parser.pending_bytes and now_s - last_rx_s > _FRAME_GAP_S:
                    events = self._parser.resync()
                else:
                    events = []
                replies = [self._reply_bytes(self.board.handle(e, now_s)) for e in events]
                self.board.advance(now_s)
            for reply in replies:
                self._send(reply)

    def _reply_bytes(self, reply: Frame) -> bytes:
        """The reply as sent, with the faults applied (called under the lock)."""
        if self._silent:
            return b""
        seq = reply.seq
        if self._wrong_sequence:
            self._wrong_sequence -= 1
            seq = (seq - 1) & 0xFF
        data = bytearray(encode_frame(seq, reply.message_type, reply.payload))
        if self._corrupt:
            self._corrupt -= 1
            data[5 + len(reply.payload) // 2 if reply.payload else 4] ^= 0x10
        if self._duplicate:
            self._duplicate -= 1
            data.extend(bytes(data))
        return bytes(data)

    def _receive(self) -> bytes:
        """What arrived within one poll period (b"" if nothing)."""
        if self._master_fd is not None:
            readable, _, _ = select.select([self._master_fd], [], [], _POLL_S)
            if not readable:
                return b""
            try:
                return os.read(self._master_fd, 4096)
            except (BlockingIOError, InterruptedError):
                return b""
            except OSError:  # the driver side is gone for good
                return b""
        if self._listener is None:
            self._stopping.wait(_POLL_S)
            return b""
        sockets = [self._listener] + ([self._client] if self._client else [])
        readable, _, _ = select.select(sockets, [], [], _POLL_S)
        if self._listener in readable:
            self._accept()
        if self._client is not None and self._client in readable:
            try:
                data = self._client.recv(4096)
            except (BlockingIOError, InterruptedError):
                return b""
            except OSError:
                data = b""
            if not data:  # the driver closed its end
                self._client.close()
                self._client = None
            return data
        return b""

    def _accept(self) -> None:
        assert self._listener is not None
        try:
            client, _ = self._listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        if self._client is not None:  # one host at a time: the newest wins
            self._client.close()
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client = client
        with self._lock:
            self._parser.reset()

    def _send(self, data: bytes) -> None:
        if not data:
            return
        if self._master_fd is None and self._client is None:
            return
        # counted before it goes: the host may act on a reply before this thread runs again
        self.replies_sent += 1
        try:
            if self._master_fd is not None:
                os.write(self._master_fd, data)
            else:
                self._client.sendall(data)
        except (OSError, AttributeError):  # nobody reading, or the host went away: lost
            self.replies_sent -= 1

    def _close_transport(self) -> None:
        for name in ("_master_fd", "_slave_fd"):
            fd = getattr(self, name)
            if fd is not None:
                setattr(self, name, None)
                os.close(fd)
        for name in ("_client", "_listener"):
            sock = getattr(self, name)
            if sock is not None:
                setattr(self, name, None)
                sock.close()
