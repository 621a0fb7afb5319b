"""udsoncan's own client as a tester in the SIL, lock-step with simulated time.

``simulate(uds_session=fn)`` (``SilConfig.uds_session``) runs ``fn(client, tester)``
with a real :class:`udsoncan.client.Client` whose connection is
:class:`LockstepConnection`: its requests go out through can-isotp's layer (the
same ISO-TP code the TCU's server runs, its timers on simulated time) as frames on
the SIL's virtual bus, and a wait for a response *is* simulated time passing:
``fn`` runs in a thread of its own, but never at the same time as the loop.  Each
time it waits (for a response, or ``tester.sleep(s)``), the loop runs tick by tick
until the response is there or the wait's time has passed in simulated time, then
hands it over and waits for ``fn``'s next wait.  The run is as deterministic as one
without a tester; udsoncan's P2 / P2* timeouts are taken as simulated seconds.

``fn``'s exception ends the run with that exception; ``fn`` returning ends the
tester (the run goes on).  Every request and final response is kept in
``exchanges`` (and ``diag.csv``), as the scripted tester's
(:mod:`tools.sim.diag_script`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import can
from udsoncan.client import Client
from udsoncan.connections import BaseConnection
from udsoncan.exceptions import TimeoutException

from tools.sim.diag_script import DiagExchange, SimTesterNode, ticks_before
from tools.sim.uds_config import client_config

#: a tester session: called with the client (opened) and the tester (its sleep)
UdsSession = Callable[[Client, "LockstepTester"], None]


class _Ended(Exception):
    """The run ended while the session still waited (it is not resumed)."""


class LockstepConnection(BaseConnection):
    """udsoncan's connection to the TCU through :class:`LockstepTester`."""

    def __init__(self, tester: LockstepTester) -> None:
        super().__init__("cvtbench SIL")
        self.tester = tester
        self._open = False

    def open(self) -> LockstepConnection:
        self._open = True
        return self

    def close(self) -> None:
        self._open = False

    def is_open(self) -> bool:
        return self._open

    def __exit__(self, *exc: object) -> None:
        self.close()

    def empty_rxqueue(self) -> None:
        self.tester.responses.clear()

    def specific_send(self, payload: bytes, timeout: float | None = None) -> None:
        self.tester.send(payload)

    def specific_wait_frame(self, timeout: float | None = None) -> bytes | None:
        got = self.tester.wait(2.0 if timeout is None else timeout, for_response=True)
        if got is None:
            raise TimeoutException(f"no response in {timeout} s (simulated)")
        return got


class LockstepTester(SimTesterNode):
    """The tester node in the SIL loop: ``poll(now_s)`` each tick, ``on_frame`` for
    the frames it hears (the loop's interface of a tester, as ``DiagTester``)."""

    def __init__(self, session: UdsSession, start_s: float = 0.5,
                 config: dict[str, Any] | None = None) -> None:
        super().__init__()
        self.session = session
        self.start_s = start_s
        #: udsoncan's client configuration (a dict of its keys; typed Any as udsoncan's
        #: ClientConfig TypedDict takes one)
        self.config: Any = client_config() if config is None else config
        self.responses: list[bytes] = []
        self.error: BaseException | None = None
        # the hand-over: exactly one of the loop and the session runs at a time
        self._turn = threading.Condition()
        self._session_runs = False
        self._wait_until_s: float | None = None  # the session waits until then
        self._wait_for_response = False
        self._handed: bytes | None = None
        self._done = False
        self._ended = False
        self._thread: threading.Thread | None = None

    # -- the session's side (its thread) ---------------------------------------
    @property
    def now_s(self) -> float:
        """Simulated time, as the loop last ticked."""
        return self._now_s

    def send(self, payload: bytes) -> None:
        self.exchanges.append(DiagExchange(self._now_s, bytes(payload)))
        self.layer.send(payload)

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` of simulated time pass (the loop runs meanwhile)."""
        self.wait(seconds, for_response=False)

    def wait(self, seconds: float, for_response: bool) -> bytes | None:
        """Hand the turn to the loop until a response (``for_response``) or until
        ``seconds`` of simulated time passed; the response, or None."""
        with self._turn:
            if for_response and self.responses:
                return self.responses.pop(0)
            self._wait_until_s = self._now_s + seconds
            self._wait_for_response = for_response
            self._handed = None
            self._session_runs = False
            self._turn.notify_all()
            self._turn.wait_for(lambda: self._session_runs or self._ended)
            if not self._session_runs:
                raise _Ended
            return self._handed

    def _run_session(self) -> None:
        with self._turn:  # start only when the loop hands the first turn
            self._turn.wait_for(lambda: self._session_runs)
        try:
            with Client(LockstepConnection(self), config=self.config) as client:
                self.session(client, self)
        except _Ended:
            pass
        except BaseException as exc:  # noqa: BLE001 - handed to the loop, raised there
            self.error = exc
        with self._turn:
            self._done = True
            self._session_runs = False
            self._turn.notify_all()

    # -- the loop's side ---------------------------------------------------------
    def _take_responses(self) -> None:
        while self.layer.available():
            data = self.layer.recv()
            if data is None:
                continue
            response = bytes(data)
            self.responses.append(response)
            if response[:1] == b"\x7f" and response[2:3] == b"\x78":
                continue  # pending: udsoncan waits on (P2*), the final one follows
            for ex in reversed(self.exchanges):
                if ex.response_s is None:
                    ex.response_s, ex.response = self._now_s, response
                    break

    def _hand_turn(self) -> None:
        """Run the session until it waits again (or ends)."""
        with self._turn:
            self._session_runs = True
            self._turn.notify_all()
            self._turn.wait_for(lambda: not self._session_runs)
        if self.error is not None:
            error, self.error = self.error, None
            raise error

    def quiet_ticks(self, t_us: int, period_us: int, limit: int) -> int:
        """The ticks after the one at ``t_us`` (at most ``limit``) at which :meth:`poll`
        would send nothing, hand no turn to the session and change nothing but its clock,
        with no frame reaching the tester: before the session starts or its wait ends
        (0 with its layer busy or a response waiting; ``limit`` once it ended).  The
        lock-step lane's compiled call runs them (:mod:`tools.sim.lockstep_kernel`)
        with the TCU's diagnostic server idle, so no response can come then."""
        if not self.layer_idle() or self.responses:
            return 0
        if self._thread is None:
            start_s = self.start_s
            return ticks_before(t_us, period_us, limit, lambda now_s: now_s + 1e-9 >= start_s)
        if self._done:
            return limit
        until_s = self._wait_until_s
        if until_s is None:
            return 0
        return ticks_before(t_us, period_us, limit, lambda now_s: now_s + 1e-9 >= until_s)

    def poll(self, now_s: float) -> list[can.Message]:
        """The tester's frames at ``now_s`` (the session runs here when its wait is over)."""
        self._at(now_s)
        self._take_responses()
        if self._thread is None and now_s + 1e-9 >= self.start_s:
            self._thread = threading.Thread(target=self._run_session, name="uds-session",
                                            daemon=True)
            self._thread.start()
            self._hand_turn()
        elif self._thread is not None and not self._done:
            got = self.responses.pop(0) if self._wait_for_response and self.responses else None
            if got is not None or (self._wait_until_s is not None
                                   and now_s + 1e-9 >= self._wait_until_s):
                self._handed = got
                self._hand_turn()
        self.layer.process()
        return self._out

    def close(self) -> None:
        """End the session's thread if it still waits (the run is over)."""
        with self._turn:
            self._ended = True
            self._turn.notify_all()
        if self._thread is not None:
            self._thread.join(5.0)
