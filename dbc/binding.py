"""Signals bound by name: resolved once, at start-up, from the DBC.

Code that moves signal values between frames and vectors (the nodes, the
compiled step's input and output layout, the plant's frame layout, the SIL's
columns, the analysis columns) names the signals it wants; a
:class:`Binding` turns those names into positions and scales once, so no
module keeps its own index tuple or copy of a DBC scale factor.  Adding a
signal means: the DBC, the binding's user (one name in a tuple), and the step
that uses it.

A name is ``"Message.Signal"`` or, where the signal name is unique in the
DBC, just ``"Signal"``.

>>> from dbc.codec import default_codec
>>> b = bind(default_codec(), ("PLANT_Driver.VehicleSpeed", "ActualRatio"))
>>> b.messages, b.positions, b.scales
(('PLANT_Driver', 'PLANT_Powertrain'), (2, 1), (0.01, 0.001))
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from dbc.codec import Codec, MessageSpec, SignalSpec


class BindingError(KeyError):
    """A bound name is not in the DBC (or is ambiguous)."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True, slots=True)
class Binding:
    """Named signals, in the order they were asked for."""

    #: the names as asked for
    names: tuple[str, ...]
    #: ``Message.Signal`` of each
    qualified: tuple[str, ...]
    #: the message of each signal
    messages: tuple[str, ...]
    #: the signal's position among its message's application signals
    #: (:attr:`dbc.codec.MessageSpec.signals`, i.e. in a receiver's raw list)
    positions: tuple[int, ...]
    scales: tuple[float, ...]
    offsets: tuple[float, ...]
    specs: tuple[SignalSpec, ...]

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of ``name`` (as asked for, qualified, or the bare signal name)."""
        for i, (n, q) in enumerate(zip(self.names, self.qualified, strict=True)):
            if name in (n, q, q.partition(".")[2]):
                return i
        raise BindingError(f"{name!r} is not bound (bound: {', '.join(self.names)})")

    def to_physical(self, i: int, raw: int | float) -> float:
        return raw * self.scales[i] + self.offsets[i]


def resolve(codec: Codec, name: str) -> tuple[MessageSpec, int]:
    """``(message, position)`` of ``"Message.Signal"`` or a unique ``"Signal"``."""
    if "." in name:
        msg_name, _, sig_name = name.partition(".")
        try:
            spec = codec.message(msg_name)
        except KeyError:
            raise BindingError(f"{name!r}: no message {msg_name!r} in the DBC") from None
        for i, sig in enumerate(spec.signals):
            if sig.name == sig_name:
                return spec, i
        raise BindingError(
            f"{name!r}: message {msg_name} has no signal {sig_name!r} "
            f"(it has: {', '.join(s.name for s in spec.signals)})"
        )
    found = [(spec, i) for spec in codec.by_id.values()
             for i, sig in enumerate(spec.signals) if sig.name == name]
    if not found:
        raise BindingError(f"{name!r}: no such signal in the DBC")
    if len(found) > 1:
        raise BindingError(f"{name!r} is in {', '.join(s.name for s, _ in found)}: "
                           "name it as Message.Signal")
    return found[0]


def bind(codec: Codec, names: Iterable[str]) -> Binding:
    """Resolve ``names`` against ``codec``'s DBC."""
    names = tuple(names)
    resolved = [resolve(codec, n) for n in names]
    specs = tuple(spec.signals[i] for spec, i in resolved)
    return Binding(
        names=names,
        qualified=tuple(f"{spec.name}.{sig.name}" for (spec, _), sig in zip(resolved, specs,
                                                                          strict=True)),
        messages=tuple(spec.name for spec, _ in resolved),
        positions=tuple(i for _, i in resolved),
        scales=tuple(sig.scale for sig in specs),
        offsets=tuple(sig.offset for sig in specs),
        specs=specs,
    )


def bind_message(codec: Codec, message: str, names: Iterable[str]) -> Binding:
    """Bind signals of one message (``names`` without the message prefix); a message
    that lacks one, or has an application signal not named, is an error, so a
    node that packs the whole message can't silently leave a signal at 0."""
    names = tuple(names)
    spec = codec.message(message)
    have = {s.name for s in spec.signals}
    missing = [n for n in names if n not in have]
    extra = [s.name for s in spec.signals if s.name not in names]
    if missing or extra:
        raise BindingError(
            f"DBC message {message}: " + "; ".join(
                part for part in (
                    f"no signal {', '.join(missing)}" if missing else "",
                    f"signal {', '.join(extra)} not bound by this node" if extra else "",
                ) if part)
        )
    return bind(codec, (f"{message}.{n}" for n in names))
