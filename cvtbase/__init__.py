"""The bottom layer: what every other package may use and which uses none of them.

* :mod:`cvtbase.errors`: the errors a user can act on (one line, exit 2);
* :mod:`cvtbase.config`: strict YAML loading into frozen dataclasses;
* :mod:`cvtbase.csvio`: strict CSV columns (pedal traces, drive cycles);
* :mod:`cvtbase.jit`: the one numba helper every compiled kernel uses;
* :mod:`cvtbase.metrics`: small numeric measures of traces.

Layers (``tests/meta/test_layers.py`` enforces them): ``cvtbase`` <- ``dbc`` <-
``ecu``, ``plant_emulator`` (never each other) <- ``tools`` <- ``cvtbench``.
"""
