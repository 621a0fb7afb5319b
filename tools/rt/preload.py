"""What hil's node processes run, loaded once in hil before it forks them.

``cvtbench hil`` forks its recorder, TCU and plant from itself on Linux
(:func:`tools.rt.procs.start_forked`).  :func:`preload_nodes` first imports what
those commands import when they run and calls each compiled kernel they call
(numba loads a kernel's machine code at its first call in a process), so every
child starts with them in place: natively a node's start is about 1 s of imports
and kernel loading, in the emulated vcan guest 15 s and more, once per process
on its one CPU.
"""

from __future__ import annotations

import time


def preload_nodes() -> float:
    """Import the node commands' modules and load their kernels here; the seconds taken."""
    started = time.monotonic()
    # start-up: all of this only in hil's forking process, when it starts its nodes
    import ecu.uds  # noqa: F401
    import tools.rt.bus  # noqa: F401
    import tools.rt.degraded  # noqa: F401
    import tools.rt.realtime  # noqa: F401
    import tools.rt.record  # noqa: F401
    import tools.sim.faults  # noqa: F401
    import tools.sim.sil  # noqa: F401
    from dbc.codec import default_codec
    from ecu.calibration import load_calibration
    from ecu.dtc import DtcMemory
    from ecu.node import EcuNode
    from plant_emulator.node import PlantNode
    from plant_emulator.params import load_vehicle_params
    from plant_emulator.plant import Plant

    codec = default_codec()
    tcu = EcuNode(codec, load_calibration(), dtc_memory=DtcMemory.load(None))  # its step
    params = load_vehicle_params()
    plant = Plant(params, "cvt")
    plant.reset()
    node = PlantNode(plant, codec)
    # the frames as a bus gives them (a bytearray each): the receive checks' kernels
    for msg in node.frames_due(0, 0.0):
        tcu.receive(msg.arbitration_id, bytearray(msg.data), 0.0)
    for msg in tcu.tick(0.0):
        node.rx.receive(msg.arbitration_id, bytearray(msg.data), 0.0)
    node.apply_inputs(0.0)
    plant.advance(10, params.sim.dt_s)
    return time.monotonic() - started
