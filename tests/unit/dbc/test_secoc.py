"""SecOC-style authentication (dbc.secoc and the receiver): layout, freshness, rejections."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("cryptography", reason="the 'secoc' extra (pip install 'cvtbench[secoc]')")

from cryptography.hazmat.primitives import cmac  # noqa: E402
from cryptography.hazmat.primitives.ciphers import algorithms  # noqa: E402

from cvtbase.errors import InputError  # noqa: E402
from dbc.codec import default_codec  # noqa: E402
from dbc.receive import REJECT_REASONS, Receiver  # noqa: E402
from dbc.secoc import (  # noqa: E402
    FRESHNESS_WINDOW_MS,
    FV_TX_BITS,
    MAC_BITS,
    SECURED,
    SecOc,
    load_key,
)

KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")  # RFC 4493's key
OTHER_KEY = bytes(range(16))
CODEC = default_codec()
COMMAND = CODEC.message("TCU_Command")
COMMAND_AUTH = CODEC.message("TCU_CommandAuth")


def command(counter: int, ratio_raw: int = 2000) -> bytes:
    raws = [0] * len(COMMAND.signals)
    raws[COMMAND.index("RatioCommand")] = ratio_raw
    raws[COMMAND.index("TcuState")] = 1
    return CODEC.pack_raw(COMMAND, raws, counter)


def plant_rx(key: bytes = KEY) -> Receiver:
    return Receiver(CODEC, "PLANT", required=("TCU_Command",), exclusive=("TCU_Command",),
                    secoc=SecOc(key, CODEC))


def send(rx: Receiver, tx: SecOc, counter: int, now_s: float, ratio_raw: int = 2000,
         sign_at_s: float | None = None) -> tuple[bytes, tuple[int, bytes]]:
    """TCU_Command and its authenticator through ``rx``; returns both frames."""
    data = command(counter, ratio_raw)
    auth = tx.sign(COMMAND.frame_id, data, now_s if sign_at_s is None else sign_at_s)
    rx.receive(COMMAND.frame_id, data, now_s)
    rx.receive(auth[0], auth[1], now_s)
    return data, auth


def nonzero(rx: Receiver) -> dict[str, int]:
    counts = rx.counts.as_dict()
    return {r: counts[r] for r in REJECT_REASONS if counts[r]}


# -- the MAC and the authenticator frame's layout -----------------------------------------
def test_the_cmac_is_aes_cmac_of_rfc_4493() -> None:
    c = cmac.CMAC(algorithms.AES(KEY))
    c.update(bytes.fromhex("6bc1bee22e409f96e93d7e117393172a"))
    assert c.finalize().hex() == "070a16b46b4d4144f79bdd9dd04a287c"  # RFC 4493, example 2


def test_the_authenticator_frame_layout() -> None:
    tx = SecOc(KEY, CODEC)
    data = command(counter=7)
    auth_id, auth = tx.sign(COMMAND.frame_id, data, now_s=12.345)
    assert auth_id == COMMAND_AUTH.frame_id == 0xA2 and len(auth) == 8
    # a valid CRC and the Authentic PDU's alive counter (the message link)
    assert Receiver(CODEC, "PLANT").codec.checker(COMMAND_AUTH)(auth, [0, 0]) == 0
    assert CODEC.counter_of(COMMAND_AUTH, auth) == 7
    fv = 12345  # the freshness value: simulated milliseconds (epoch 0)
    fv_field, mac_field = CODEC.unpack_raw(COMMAND_AUTH, auth)
    assert fv_field == fv & ((1 << FV_TX_BITS) - 1)
    # MAC: the 28 most significant bits of AES-CMAC over ID (2 bytes), payload, FV (8 bytes)
    c = cmac.CMAC(algorithms.AES(KEY))
    c.update(COMMAND.frame_id.to_bytes(2, "big") + data + fv.to_bytes(8, "big"))
    assert mac_field == int.from_bytes(c.finalize()[:4], "big") >> (32 - MAC_BITS)
    # fields where the DBC says: FV bits 12..35, MAC bits 36..63
    word = int.from_bytes(auth, "little")
    assert (word >> 12) & 0xFFFFFF == fv_field and word >> 36 == mac_field


def test_every_secured_message_has_an_authenticator_of_the_same_cycle_and_sender() -> None:
    for name, auth_name in SECURED.items():
        spec, auth = CODEC.message(name), CODEC.message(auth_name)
        assert auth.cycle_time_ms == spec.cycle_time_ms
        assert auth.senders == spec.senders and auth.receivers == spec.receivers
        assert [s.length for s in auth.signals] == [FV_TX_BITS, MAC_BITS]


# -- freshness --------------------------------------------------------------------------------
def test_the_sender_freshness_value_is_monotonic_per_message() -> None:
    tx = SecOc(KEY, CODEC)
    values = [tx.next_fv(COMMAND.frame_id, t) for t in (1.0, 1.0, 1.0, 0.5, 2.0)]
    assert values == [1000, 1001, 1002, 1003, 2000]
    assert tx.next_fv(CODEC.message("PLANT_Driver").frame_id, 1.0) == 1000  # its own


def test_a_real_time_sender_starts_at_the_wall_clock() -> None:
    tx = SecOc(KEY, CODEC, wall_ms=lambda: 1_700_000_000_000)
    assert tx.clock_ms(3.0) == 1_700_000_000_000  # read once, at the first frame
    assert tx.clock_ms(4.5) == 1_700_000_001_500


@pytest.mark.parametrize("offset_ms", [0, 1, -1, 5000, -5000, (1 << 23) - 1, -(1 << 23) + 1])
def test_the_full_freshness_value_is_rebuilt_near_the_receiver_clock(offset_ms: int) -> None:
    clock = 1_765_000_000_000
    fv = clock + offset_ms
    assert SecOc.rebuild_fv(fv & ((1 << FV_TX_BITS) - 1), clock) == fv


def test_the_freshness_window() -> None:
    rx, tx = plant_rx(), SecOc(KEY, CODEC)
    lag_s = (FRESHNESS_WINDOW_MS - 100) / 1000
    # a sender whose clock is 0.9 s behind: within the window
    send(rx, tx, 0, now_s=10.0, sign_at_s=10.0 - lag_s)
    send(rx, tx, 1, now_s=10.01, sign_at_s=10.01 - lag_s)
    assert rx.counts.accepted == 2
    # 0.3 s later, its frame signed 10 ms after the last one: 1.2 s behind, MAC right
    send(rx, tx, 14, now_s=10.32, sign_at_s=10.02 - lag_s)
    assert rx.counts.accepted == 2 and nonzero(rx) == {"auth_freshness": 1}


def test_a_replayed_secured_frame_is_rejected() -> None:
    rx, tx = plant_rx(), SecOc(KEY, CODEC)
    sent = [send(rx, tx, k, now_s=1.0 + k / 100) for k in range(5)]
    assert rx.counts.accepted == 5
    # the last two frames again, 10 ms later: MAC right, freshness value not new
    data, (auth_id, auth) = sent[-1]
    rx.receive(COMMAND.frame_id, data, 1.05)
    rx.receive(auth_id, auth, 1.05)
    assert rx.counts.accepted == 5 and nonzero(rx) == {"auth_freshness": 1}
    # and an older pair, with its counter one ahead of the last one (counter + 1)
    data, (auth_id, auth) = sent[0]
    rx.receive(COMMAND.frame_id, command(5), 1.05)
    rx.receive(auth_id, CODEC.pack_raw(COMMAND_AUTH, CODEC.unpack_raw(COMMAND_AUTH, auth), 5),
               1.05)
    assert rx.counts.accepted == 5
    # the genuine sender goes on: nothing lost, no counter error from the replays
    send(rx, tx, 5, now_s=1.06)
    assert rx.counts.accepted == 6 and rx.counts.counter == 0
    assert nonzero(rx) == {"auth_freshness": 1, "auth_mac": 1}


def test_a_wrong_key_is_rejected() -> None:
    rx = plant_rx(KEY)
    for k in range(3):
        send(rx, SecOc(OTHER_KEY, CODEC), k, now_s=1.0 + k / 100)
    rx.update(1.2)
    assert rx.counts.accepted == 0 and nonzero(rx) == {"auth_mac": 3}
    assert not rx.inputs_valid(1.2)


def test_a_secured_frame_without_its_authenticator_is_rejected() -> None:
    rx, tx = plant_rx(), SecOc(KEY, CODEC)
    send(rx, tx, 0, now_s=1.0)
    rx.receive(COMMAND.frame_id, command(1), 1.01)  # no authenticator follows
    assert rx.counts.accepted == 1 and nonzero(rx) == {}
    rx.update(1.03)  # waited two cycle times: may still come
    assert nonzero(rx) == {}
    rx.update(1.031)  # waited longer
    assert nonzero(rx) == {"auth_missing": 1}
    rx.receive(COMMAND_AUTH.frame_id, tx.sign(COMMAND.frame_id, command(9), 1.04)[1], 1.04)
    assert nonzero(rx) == {"auth_missing": 2}  # an authenticator with nothing to link to


def test_a_forged_frame_before_the_genuine_one_does_not_displace_it() -> None:
    rx, tx = plant_rx(), SecOc(KEY, CODEC)
    send(rx, tx, 0, now_s=1.0)
    genuine = command(1)
    auth = tx.sign(COMMAND.frame_id, genuine, 1.01)
    # the impostor's frame first, with the same counter and the genuine authenticator
    # copied after it (the best it can do without the key), then the genuine pair
    rx.receive(COMMAND.frame_id, command(1, ratio_raw=4714), 1.01)
    rx.receive(auth[0], auth[1], 1.01)
    assert rx.counts.accepted == 1
    rx.receive(COMMAND.frame_id, genuine, 1.01)
    rx.receive(auth[0], auth[1], 1.01)
    assert rx.counts.accepted == 2 and nonzero(rx) == {"auth_mac": 1}
    assert rx.raw("TCU_Command")[COMMAND.index("RatioCommand")] == 2000


def test_restarts_resynchronise() -> None:
    rx, tx = plant_rx(), SecOc(KEY, CODEC)
    send(rx, tx, 0, now_s=5.0)
    # the sender restarts 2 s later (new state): its values are greater, taken at once
    # (its alive counter restarts too; 200 frames on, so the stale check sees no jump)
    send(rx, SecOc(KEY, CODEC), 200 % 16, now_s=7.0)
    assert rx.counts.accepted == 2 and nonzero(rx) == {}
    # the receiver restarts: it takes the first valid frame
    rx2 = plant_rx()
    send(rx2, tx, 1, now_s=7.01)
    assert rx2.counts.accepted == 1


def test_a_damaged_authenticator_is_told_from_a_forged_one() -> None:
    rx, tx = plant_rx(), SecOc(KEY, CODEC)
    data = command(0)
    auth_id, auth = tx.sign(COMMAND.frame_id, data, 1.0)
    damaged = bytearray(auth)
    damaged[0] ^= 0xFF  # a CRC error: the frame waits for a good authenticator
    rx.receive(COMMAND.frame_id, data, 1.0)
    rx.receive(auth_id, damaged, 1.0)
    rx.receive(auth_id, auth, 1.001)
    assert rx.counts.accepted == 1 and nonzero(rx) == {}


def test_without_secoc_authenticators_are_ignored_and_frames_taken_as_they_are() -> None:
    rx = Receiver(CODEC, "PLANT", required=("TCU_Command",))
    tx = SecOc(KEY, CODEC)
    send(rx, tx, 0, now_s=1.0)
    assert rx.counts.accepted == 1 and rx.counts.ignored == 1 and rx.counts.rejected == 0


# -- the key file -------------------------------------------------------------------------------
def test_key_files(tmp_path: Path) -> None:
    binary = tmp_path / "k.bin"
    binary.write_bytes(KEY)
    assert load_key(binary) == KEY
    text = tmp_path / "k.hex"
    text.write_text(KEY.hex().upper() + "\n")
    assert load_key(text) == KEY
    for name, content in (("short.hex", "00112233"), ("bad.hex", "zz" * 16),
                          ("long.bin", "00" * 17), ("empty", "")):
        path = tmp_path / name
        path.write_text(content)
        with pytest.raises(InputError, match=name):
            load_key(path)
    with pytest.raises(InputError, match="missing.key"):
        load_key(tmp_path / "missing.key")
