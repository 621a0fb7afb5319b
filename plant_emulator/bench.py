"""Per-step cost of the plant: ``python -m plant_emulator.bench`` prints us/step."""

from __future__ import annotations

import time

from plant_emulator.params import load_vehicle_params
from plant_emulator.plant import Plant


def per_step_us(transmission: str, steps: int = 200_000, repeats: int = 3) -> float:
    plant = Plant(load_vehicle_params(), transmission)
    best = float("inf")
    for _ in range(repeats):
        plant.reset()
        plant.pedal_pct = 60.0
        start = time.perf_counter()
        for k in range(steps):
            if k % 10_000 == 0:  # tip in / back out: shifts, lock-up, ratio changes
                plant.pedal_pct = 30.0 if plant.pedal_pct == 60.0 else 60.0
            plant.step()
        best = min(best, (time.perf_counter() - start) / steps * 1e6)
    return best


def main() -> None:
    for transmission in ("cvt", "at"):
        print(f"{transmission}: {per_step_us(transmission):.2f} us per 1 ms step")


if __name__ == "__main__":
    main()
