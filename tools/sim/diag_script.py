"""A scripted UDS tester in the SIL: requests at given simulated times.

``cvtbench sim --diag-script FILE``: each line of FILE is ``TIME REQUEST``,
the simulated time in seconds and the request's bytes in hex (``1.5 22F190``,
``2 10 03``: spaces inside the hex are allowed); ``#`` starts a comment.
A request ending in ``KEY`` has the SecurityAccess key of the last seed the
TCU sent appended (``27 02 KEY``; :func:`ecu.uds.security_key`), so a script
can unlock the TCU.  The
tester is a third node on the SIL's virtual bus, an ISO-TP transport layer
(can-isotp's non-threaded logic, its timers on simulated time) sending on
0x7E1 and listening on 0x7E9: its frames and the TCU's responses are in
bus.log like every other frame, and each exchange is written to
``diag.csv`` (time of the request, request, time of the final response,
response; a request still unanswered at the end has an empty response).

A request is sent at its time, or once the previous exchange ended; a
response pending (0x7F xx 0x78) is not final.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import can

from cvtbase.errors import InputError
from ecu import uds


@dataclass(frozen=True)
class DiagStep:
    time_s: float
    request: bytes
    #: append the key of the last seed
    with_key: bool = False


@dataclass
class DiagExchange:
    time_s: float
    request: bytes
    response_s: float | None = None
    response: bytes = b""


def read_diag_script(path: str | Path) -> tuple[DiagStep, ...]:
    """The script's steps in time order; a bad line: one error naming file and line."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the diagnostic script ({exc})") from None
    steps = []
    for number, line in enumerate(text.splitlines(), 1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        parts = body.split(None, 1)
        where = f"{path}:{number}"
        try:
            time_s = float(parts[0])
        except ValueError:
            raise InputError(f"{where}: {parts[0]!r} is not a time in seconds") from None
        if not 0.0 <= time_s < 1e7:
            raise InputError(f"{where}: time {parts[0]} out of 0..1e7 s")
        hex_text = "".join(parts[1].split()) if len(parts) > 1 else ""
        with_key = hex_text.upper().endswith("KEY")
        if with_key:
            hex_text = hex_text[:-3]
        try:
            request = bytes.fromhex(hex_text)
        except ValueError:
            raise InputError(f"{where}: {hex_text!r} is not a request in hex bytes") from None
        if not 1 <= len(request) <= 4095:
            raise InputError(f"{where}: a request of 1..4095 bytes expected")
        steps.append(DiagStep(time_s, request, with_key))
    steps.sort(key=lambda s: s.time_s)
    return tuple(steps)


class SimTesterNode:
    """A tester node in the SIL loop: can-isotp's layer to the TCU (0x7E1 / 0x7E9)
    with its timers on simulated time; ``on_frame`` for the frames it hears,
    ``_at(now_s)`` at the start of each tick's ``poll``."""

    def __init__(self) -> None:
        self.exchanges: list[DiagExchange] = []
        self._now_s = 0.0
        self._now_ns = 0
        self._out: list[can.Message] = []
        self._rx: list[uds.isotp.CanMessage] = []
        self.layer = uds._Layer(
            clock=lambda: self._now_ns,
            rxfn=lambda timeout: self._rx.pop(0) if self._rx else None,
            txfn=self._txfn,
            address=uds.isotp.Address(uds.isotp.AddressingMode.Normal_11bits,
                                      txid=uds.PHYSICAL_ID, rxid=uds.RESPONSE_ID),
            params={"tx_padding": uds.PADDING, "tx_data_length": 8, "blocksize": 0,
                    "stmin": 0})

    def _txfn(self, msg: object) -> None:
        self._out.append(can.Message(timestamp=self._now_s, arbitration_id=msg.arbitration_id,  # type: ignore[attr-defined]
                                     is_extended_id=False, data=bytearray(msg.data)))  # type: ignore[attr-defined]

    def on_frame(self, msg: can.Message) -> None:
        if msg.arbitration_id == uds.RESPONSE_ID and not msg.is_extended_id:
            self._rx.append(uds.isotp.CanMessage(arbitration_id=msg.arbitration_id,
                                                 data=bytes(msg.data)))

    def _at(self, now_s: float) -> None:
        """The tick's time; its frames collected afresh; the layer run once."""
        self._now_s = now_s
        self._now_ns = round(now_s * 1e9)
        self._out = []
        self.layer.process()

    def write_csv(self, path: str | Path) -> None:
        write_exchanges_csv(self.exchanges, path)

    def layer_idle(self) -> bool:
        """Nothing in the tester's transport layer: no frame heard waiting, no message
        being sent or received, none received waiting to be read."""
        layer = self.layer
        return (not self._rx and not layer.available()
                and layer.rx_state == uds.TransportLayerLogic.RxState.IDLE
                and layer.tx_state == uds.TransportLayerLogic.TxState.IDLE)


def ticks_before(t_us: int, period_us: int, limit: int, due: Callable[[float], bool]) -> int:
    """How many of the ``limit`` ticks after the one at ``t_us`` come before the first
    at which ``due(now_s)`` holds (``now_s`` as the loop computes it), ``limit`` if none."""
    for k in range(1, limit + 1):
        if due((t_us + k * period_us) / 1e6):
            return k - 1
    return limit


class DiagTester(SimTesterNode):
    """The scripted tester (see the module's text)."""

    def __init__(self, steps: tuple[DiagStep, ...]) -> None:
        super().__init__()
        self._steps = list(steps)
        self._open: DiagExchange | None = None
        self._seed = b"\0\0\0\0"

    def quiet_ticks(self, t_us: int, period_us: int, limit: int) -> int:
        """The ticks after the one at ``t_us`` (at most ``limit``) at which :meth:`poll`
        would send nothing and change nothing but its clock, with no frame reaching the
        tester: before its next step is due and before an unanswered request's time
        runs out (0 with its layer busy).  The lock-step lane's compiled call runs them
        (:mod:`tools.sim.lockstep_kernel`) with the TCU's diagnostic server idle, so no
        response can come then."""
        if not self.layer_idle():
            return 0
        opened = self._open
        if opened is not None:  # waiting for a response: the next step only after it
            return ticks_before(t_us, period_us, limit,
                                lambda now_s: now_s - opened.time_s > 6.0)
        if not self._steps:
            return limit
        time_s = self._steps[0].time_s
        return ticks_before(t_us, period_us, limit, lambda now_s: time_s <= now_s + 1e-9)

    def poll(self, now_s: float) -> list[can.Message]:
        """The tester's frames at ``now_s``."""
        self._at(now_s)
        while self.layer.available():
            data = self.layer.recv()
            if data is None or self._open is None:
                continue
            response = bytes(data)
            if response[:1] == b"\x7f" and response[2:3] == b"\x78":
                continue  # pending: the final response follows
            self._open.response_s = now_s
            self._open.response = response
            if response[:2] == b"\x67\x01" and len(response) == 6:
                self._seed = response[2:6]
            self._open = None
        if self._open is not None and now_s - self._open.time_s > 6.0:  # P2* passed
            self._open = None
        if self._open is None and self._steps and self._steps[0].time_s <= now_s + 1e-9:
            step = self._steps.pop(0)
            request = step.request + (uds.security_key(self._seed) if step.with_key else b"")
            self._open = DiagExchange(now_s, request)
            self.exchanges.append(self._open)
            self.layer.send(request)
        self.layer.process()
        return self._out


def write_exchanges_csv(exchanges: list[DiagExchange], path: str | Path) -> None:
    """``diag.csv``: each request and its final response (times in simulated s)."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(("time_s", "request", "response_time_s", "response"))
        for ex in exchanges:
            writer.writerow((f"{ex.time_s:.2f}", ex.request.hex().upper(),
                             "" if ex.response_s is None else f"{ex.response_s:.2f}",
                             ex.response.hex().upper()))
