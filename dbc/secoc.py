"""Authenticated frames in the style of AUTOSAR SecOC (``--secoc-key FILE``, off by default).

Terms as in AUTOSAR's SecOC specification:

* *Authentic PDU*: a frame as the DBC defines it (``TCU_Command``,
  ``PLANT_Driver``, ``PLANT_Powertrain``, ``PLANT_Status``), unchanged: its
  CRC, alive counter and signals stay where they are.
* *Secured PDU*: the Authentic PDU with its truncated Freshness Value and
  truncated MAC.  A classic CAN frame with a CRC and counter has no room for
  them, so the Secured PDU is sent as two frames (AUTOSAR's "secured PDU
  collection": the Authentic PDU and a *Cryptographic PDU*, sent separately
  and linked by a *message link*): the authenticator frame
  ``<Message>Auth`` (:data:`SECURED`), right after its Authentic PDU.
* Authenticator frame layout (8 bytes, Intel, like every frame of the DBC):
  byte 0 the CRC8 and bits 8..11 the alive counter as on every frame (so a
  transmission error is told from a forgery); the counter *is* the message
  link: it equals the Authentic PDU's alive counter; bits 12..35 the
  truncated Freshness Value (:data:`FV_TX_BITS`, its low 24 bits); bits
  36..63 the truncated MAC (:data:`MAC_BITS`, the 28 most significant bits of
  the AES-128-CMAC).
* Data to authenticate: the frame ID (2 bytes, big-endian: the Data ID), the
  Authentic PDU's bytes, the complete 64-bit Freshness Value (8 bytes,
  big-endian).
* Freshness Value: per message, monotonic at the sender: each frame takes
  ``max(previous + 1, clock_ms)``, where ``clock_ms`` is the sender's time in
  milliseconds since the Unix epoch (real time: the wall clock at start plus
  the node's own clock; simulated time: the simulated milliseconds).  A
  restarted sender therefore continues above every value it sent before
  without a non-volatile store (its frames come at most one per millisecond).
  The receiver rebuilds the complete value from the truncated one as the
  value with those low bits nearest to its own ``clock_ms``, checks the MAC,
  then accepts it only if it is greater than the last one it accepted for
  that message (a replay is never greater) and within
  :data:`FRESHNESS_WINDOW_MS` of its clock (an old frame held back or
  recorded, a sender whose clock is off).  A receiver that restarts takes the
  first valid frame (nothing to compare with); a sender that restarts is
  taken at once (its values are greater).  The two nodes' clocks must agree
  within the window (one machine in ``hil``; NTP on a bench of several).
* Verification failure handling: the Secured PDU is dropped and counted by
  reason (:data:`REASONS`); the application sees a lost frame (the TCU's
  timeouts and DEGRADED, the plant's own shift map when the command stream
  is lost), as AUTOSAR's "drop the PDU" handling.

The receiving side (:class:`dbc.receive.Receiver` with a :class:`SecOc`)
holds an Authentic PDU until its authenticator arrives and runs the checks
that keep state (counter, stale, early) only on authentic frames, so a
forged frame cannot make the genuine sender's next frame look out of
sequence.  The MAC is computed here, in the node layer, never in the TCU
step.  Needs the optional ``cryptography`` package (``pip install
'cvtbench[secoc]'``).
"""

from __future__ import annotations

import hmac
import string
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cvtbase.errors import InputError
from dbc.e2e import CRC_TABLE, CRC_XOR_OUT, id_seed

#: Authentic PDU -> its authenticator frame (the Cryptographic PDU)
SECURED = {
    "TCU_Command": "TCU_CommandAuth",
    "TCU_EngineRequest": "TCU_EngineRequestAuth",
    "PLANT_Driver": "PLANT_DriverAuth",
    "PLANT_Powertrain": "PLANT_PowertrainAuth",
    "PLANT_Status": "PLANT_StatusAuth",
}
KEY_BYTES = 16
MAC_BITS = 28
FV_TX_BITS = 24
FV_BITS = 64
#: a frame's freshness value may be this far from the receiver's clock (ms)
FRESHNESS_WINDOW_MS = 1000
#: rejection reasons (counted by :class:`dbc.receive.Receiver`):
#: ``auth_missing``  a secured frame whose authenticator did not follow within two
#:                   cycle times (or an authenticator with no secured frame to link to)
#: ``auth_mac``      its authenticator's MAC is wrong (forged, altered, another key)
#: ``auth_freshness`` the MAC is right but the freshness value is not greater than
#:                   the last accepted one (a replay) or outside the window
REASONS = ("auth_missing", "auth_mac", "auth_freshness")
VERIFY_OK, VERIFY_MAC, VERIFY_FRESHNESS = 0, 1, 2

_HEX = frozenset(string.hexdigits)


def load_key(path: str | Path) -> bytes:
    """A 128-bit key from ``path``: 16 raw bytes, or 32 hex digits (whitespace around
    them allowed).  Anything else is an :class:`InputError` naming the file."""
    try:
        data = Path(path).read_bytes()[:4097]
    except OSError as exc:
        raise InputError(f"--secoc-key {path}: cannot read it ({exc.strerror or exc})") from None
    if len(data) == KEY_BYTES:
        return data
    text = data.strip()
    try:
        digits = text.decode("ascii")
    except UnicodeDecodeError:
        digits = ""
    if len(digits) == 2 * KEY_BYTES and set(digits) <= _HEX:
        return bytes.fromhex(digits)
    raise InputError(f"--secoc-key {path}: expected a 128-bit key, as 16 bytes or 32 hex "
                     f"digits (got {len(data)} bytes)")


def _cmac(key: bytes) -> Any:
    try:
        from cryptography.hazmat.primitives import cmac
        from cryptography.hazmat.primitives.ciphers import algorithms
    except ImportError:
        raise InputError("--secoc-key needs the cryptography package: "
                         "pip install 'cvtbench[secoc]'") from None
    return cmac.CMAC(algorithms.AES(key))


class SecOc:
    """One node's SecOC: MAC, freshness values sent, freshness values accepted.

    ``wall_ms`` (real time) gives the wall clock in milliseconds; it is read
    once, at the first frame, to put the node's own clock (``now_s`` from its
    start) on the epoch.  Without it (simulated time) ``clock_ms`` is the
    simulated milliseconds.
    """

    def __init__(self, key: bytes, codec: Any, wall_ms: Callable[[], int] | None = None) -> None:
        if len(key) != KEY_BYTES:
            raise ValueError(f"a SecOC key has {KEY_BYTES} bytes")
        self._base = _cmac(key)
        self.codec = codec
        self._wall_ms = wall_ms
        self._epoch_ms: int | None = None if wall_ms is not None else 0
        #: authentic frame ID -> authenticator spec, and the reverse
        self.auth_of = {codec.message(a).frame_id: codec.message(b) for a, b in SECURED.items()}
        self.authentic_of = {spec.frame_id: fid for fid, spec in self.auth_of.items()}
        self._tx_fv: dict[int, int] = {}
        # the authenticator frames are packed and read here, in plain integers (the
        # DBC's layout, checked against the codec by the tests): per ID its CRC seed
        self._seed = {spec.frame_id: id_seed(spec.frame_id) for spec in self.auth_of.values()}
        auth = next(iter(self.auth_of.values()))
        fv_sig, mac_sig = auth.signals
        if (fv_sig.length, mac_sig.length) != (FV_TX_BITS, MAC_BITS) or auth.length != 8:
            raise ValueError(f"{auth.name}: the authenticator layout is not the one of dbc.secoc")
        self._fv_start, self._mac_start = fv_sig.start, mac_sig.start

    def clock_ms(self, now_s: float) -> int:
        """This node's time in milliseconds since the epoch (see the class doc)."""
        if self._epoch_ms is None:
            assert self._wall_ms is not None
            self._epoch_ms = int(self._wall_ms()) - round(now_s * 1000)
        return self._epoch_ms + round(now_s * 1000)

    def mac(self, frame_id: int, payload: bytes | bytearray, fv: int) -> int:
        """The truncated MAC (:data:`MAC_BITS` most significant bits of AES-CMAC)."""
        c = self._base.copy()
        c.update(frame_id.to_bytes(2, "big") + bytes(payload) + fv.to_bytes(8, "big"))
        return int.from_bytes(c.finalize()[:4], "big") >> (32 - MAC_BITS)

    def next_fv(self, frame_id: int, now_s: float) -> int:
        """The next freshness value of a message sent at ``now_s`` (monotonic)."""
        fv = max(self._tx_fv.get(frame_id, -1) + 1, self.clock_ms(now_s))
        self._tx_fv[frame_id] = fv
        return fv

    def sign(self, frame_id: int, payload: bytes | bytearray, now_s: float) -> tuple[int, bytes]:
        """The authenticator frame (ID, bytes) of an Authentic PDU sent at ``now_s``."""
        auth_id = self.auth_of[frame_id].frame_id
        fv = self.next_fv(frame_id, now_s)
        mac = self.mac(frame_id, payload, fv)
        link = payload[1] & 0x0F  # the authentic frame's alive counter
        word = (link << 8 | (fv & ((1 << FV_TX_BITS) - 1)) << self._fv_start
                | mac << self._mac_start)
        data = bytearray(word.to_bytes(8, "little"))
        data[0] = self._crc(auth_id, data)
        return auth_id, bytes(data)

    def _crc(self, auth_id: int, data: bytes | bytearray) -> int:
        reg = self._seed[auth_id]
        table = CRC_TABLE
        for i in range(1, 8):
            reg = table[reg ^ data[i]]
        return reg ^ CRC_XOR_OUT

    def read(self, auth_id: int, data: bytes | bytearray) -> tuple[int, int, int] | None:
        """(message link, truncated freshness value, truncated MAC) of an authenticator
        frame; None for a wrong length or CRC (a damaged frame, not a forged one)."""
        if len(data) != 8 or data[0] != self._crc(auth_id, data):
            return None
        word = int.from_bytes(data, "little")
        return ((word >> 8) & 0x0F, (word >> self._fv_start) & ((1 << FV_TX_BITS) - 1),
                (word >> self._mac_start) & ((1 << MAC_BITS) - 1))

    @staticmethod
    def rebuild_fv(truncated: int, clock_ms: int) -> int:
        """The complete freshness value with low bits ``truncated`` nearest to ``clock_ms``."""
        modulo = 1 << FV_TX_BITS
        fv = clock_ms - ((clock_ms - truncated) % modulo)
        if clock_ms - fv > modulo // 2:
            fv += modulo
        return fv

    def verify(self, frame_id: int, payload: bytes | bytearray, truncated_fv: int, mac: int,
               now_s: float, last_fv: int) -> tuple[int, int]:
        """(:data:`VERIFY_OK` / ``_MAC`` / ``_FRESHNESS``, the complete freshness value)."""
        now_ms = self.clock_ms(now_s)
        fv = self.rebuild_fv(truncated_fv, now_ms)
        if fv < 0:
            return VERIFY_MAC, fv
        expected = self.mac(frame_id, payload, fv)
        if not hmac.compare_digest(expected.to_bytes(4, "big"), mac.to_bytes(4, "big")):
            return VERIFY_MAC, fv
        if fv <= last_fv or abs(fv - now_ms) > FRESHNESS_WINDOW_MS:
            return VERIFY_FRESHNESS, fv
        return VERIFY_OK, fv
