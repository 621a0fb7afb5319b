"""The suite's open-bus check (tests/conftest.py) finds a bus a test leaves open."""

from __future__ import annotations

import can

from tests.conftest import close_open_buses


def test_a_bus_left_open_is_found_and_shut_down_and_a_closed_one_is_not() -> None:
    assert close_open_buses() == 0
    left = can.Bus(interface="virtual", channel="bus-check")
    closed = can.Bus(interface="virtual", channel="bus-check")
    closed.shutdown()
    assert close_open_buses() == 1  # the open one, found without a heap scan
    assert left._is_shutdown and close_open_buses() == 0
    made = can.interface.Bus(interface="virtual", channel="bus-check")  # any way of making one
    assert close_open_buses() == 1 and made._is_shutdown
