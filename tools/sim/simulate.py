"""One closed-loop run: the choices of ``cvtbench sim`` as keyword arguments.

:func:`simulate` is the one implementation behind ``cvtbench sim`` and the
Python API ``cvtbench.simulate``: it checks the choices
(:mod:`tools.sim.choices`), warms the compiled kernels up on a short run of
copies (so ``real_time_factor`` is the loop's own), runs the SIL
(:func:`tools.sim.sil.run_sil`) recording the bus into a temporary
``bus.log``, and returns a :class:`SimulationResult`: the signals, the
summary (exactly what ``summary.json`` holds: a flat object, the run's
description in the ``run_*`` keys), the frames, and
:meth:`SimulationResult.write`, which writes ``bus.log``, ``signals.csv``,
``summary.json``, with the TCU ``calibration.yaml`` (the complete calibration
it ran with), with a cycle ``cannot_follow.csv``, and with matplotlib
``overview.png``, ``tracking.png`` and ``engine_map.png`` (docs/OUTPUTS.md) through
:class:`tools.report.outputs.OutputDir`.
"""

from __future__ import annotations

import copy
import dataclasses
import shlex
import shutil
import tempfile
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cvtbase.errors import InputError
from dbc.codec import default_codec
from dbc.secoc import KEY_BYTES, SecOc, load_key
from tools.logio.column_file import plot_columns
from tools.logio.logs import read_log
from tools.metrics.summary import (
    cannot_follow_intervals,
    sil_summary,
    write_cannot_follow_csv,
    write_signals_csv,
)
from tools.report.outputs import OutputDir, json_clean, write_json
from tools.sim.choices import (
    CALIBRATION_FILE,
    calibration_yaml,
    check_choices,
    check_control,
    driver_record,
    resolve_calibration,
    resolve_drive,
    resolve_faults,
    run_keys,
    vehicle_choice,
)
from tools.sim.lanes import check_bus

DEFAULT_CYCLE = "manhattan_bus"


class SimulationResult:
    """A finished run, in memory (the bus log in a temporary file until the
    object is gone).

    ``signals``  the sampled signals, a read-only mapping ``{column: 1-D float64
                 array}`` in signals.csv's column order (one sample per 10 ms;
                 the columns of docs/OUTPUTS.md), each column read when asked for
                 from a temporary file that goes with the object
                 (:class:`tools.logio.column_file.ColumnFile`: a run's memory
                 does not grow with its length; ``dict(result.signals)`` holds
                 them all);
    ``summary``  exactly the mapping ``summary.json`` holds (NaN as None): flat,
                 the ``run_*`` keys describing the run;
    ``calibration`` the complete calibration the TCU ran with, by group (what
                 ``calibration.yaml`` holds), None without the TCU;
    ``frames``   every frame that crossed the bus, in order, as columns
                 (:class:`tools.logio.logs.FrameArrays`: ``timestamp_s``,
                 ``arbitration_id``, ``dlc``, ``data`` (n x 8 bytes),
                 ``is_extended``, ``is_remote``; ``frames.as_messages()`` gives
                 ``can.Message`` objects), read back from the bus log;
    ``write(dir)`` the files of ``cvtbench sim --out dir``.
    """

    def __init__(self, signals: Mapping[str, np.ndarray], summary: dict[str, Any],
                 log_dir: Path, cannot_follow: list[Any] | None,
                 use_tcu: bool, inputs: list[Path],
                 calibration: dict[str, Any] | None = None,
                 calibration_text: str | None = None, log_format: str = "log",
                 ratio_limits: tuple[float, float] | None = None,
                 engine_map: tuple[Any, Any] | None = None,
                 dtc: dict[str, Any] | None = None, diag: Any = None) -> None:
        self.signals = signals
        #: the TCU's DTC memory at the end of the run (what ``dtc.json`` holds: the
        #: format of ``cvtbench ecu --dtc-file``); None without the TCU
        self.dtc = dtc
        #: the scripted tester's exchanges (``diag.csv``), None without a script
        self.diag_exchanges = diag.exchanges if diag is not None else None
        self._diag = diag
        self.summary = summary
        self.calibration = calibration
        self._calibration_text = calibration_text
        self._log_dir = log_dir
        # the temporary bus.log goes with the object
        weakref.finalize(self, shutil.rmtree, str(log_dir), True)
        self._cannot_follow = cannot_follow
        self._use_tcu = use_tcu
        self._inputs = inputs
        self._frames: Any = None
        self.log_format = log_format
        self._ratio_limits = ratio_limits
        # (engine parameters, TCU calibration) for engine_map.png; None without the TCU
        self._engine_map = engine_map

    @property
    def log_path(self) -> Path:
        """The temporary bus log of the run: ``bus.log`` (candump -L), or ``bus.asc``,
        ``bus.blf``, ``bus.mf4`` for the other ``log_format``."""
        from tools.logio.recorder import log_name  # start-up: not for `import cvtbench`

        return self._log_dir / log_name(self.log_format)

    @property
    def frames(self) -> Any:
        if self._frames is None:
            self._frames = read_log(self.log_path)[0]
        return self._frames

    def write(self, out: str | Path, plots: bool = True, log: bool = True,
              csv: bool = True) -> list[str]:
        """Write the run's files into ``out`` (complete or absent, like ``cvtbench sim
        --out``); ``log`` / ``csv`` False leave out the bus log / signals.csv (``--no-log``,
        ``--no-csv``); returns the names written."""
        with OutputDir(out, self._inputs) as folder:
            if log:
                shutil.copyfile(self.log_path, folder.path(self.log_path.name))
            if csv:
                write_signals_csv(folder.path("signals.csv"), self.signals)
            if self._cannot_follow is not None:
                write_cannot_follow_csv(folder.path("cannot_follow.csv"), self._cannot_follow)
            write_json(folder.path("summary.json"), self.summary)
            if self.dtc is not None:
                write_json(folder.path("dtc.json"), self.dtc)
            if self._diag is not None:
                self._diag.write_csv(folder.path("diag.csv"))
            if self._calibration_text is not None:
                folder.path(CALIBRATION_FILE).write_bytes(self._calibration_text.encode("utf-8"))
            if plots:
                # start-up: the plotting modules only when plots are drawn
                from tools.report.plots_style import RunInfo

                info = RunInfo.from_summary(self.summary, "sim")
                # a long run's plots draw every k-th sample (plot_columns)
                _plots(folder, plot_columns(self.signals), self._use_tcu, info, self._ratio_limits,
                       self._engine_map)
        return folder.written

    def __repr__(self) -> str:
        s = self.summary
        return (f"<SimulationResult {s['run_drive_name']}: {s['duration_s']:.1f} s, "
                f"{s.get('distance_km', 0.0):.2f} km, {s.get('fuel_g', 0.0):.0f} g fuel, "
                f"{len(self.signals)} signals, {s['frames_logged']} frames>")


def api_call(name: str, given: dict[str, Any]) -> str:
    """``cvtbench.simulate(cycle='nycc', duration=30)``: the call with the arguments
    given (arrays and mappings shown by kind)."""
    def show(value: Any) -> str:
        if value is None or isinstance(value, str | int | float | bool):
            return repr(value)
        if isinstance(value, Path):
            return repr(str(value))
        if isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
            return repr(list(value))
        if isinstance(value, dict) and all(isinstance(v, str | int | float | bool | dict)
                                           for v in value.values()):
            return repr(value)
        return f"<{type(value).__name__}>"

    return f"cvtbench.{name}(" + ", ".join(f"{k}={show(v)}" for k, v in given.items()) + ")"


def simulate(
    *,
    cycle: Any = None,
    pedal: Any = None,
    mode: str = "auto",
    probability: float | None = None,
    transmission: str = "cvt",
    tcu: bool = True,
    vehicle: Any = None,
    calibration: Any = None,
    faults: Any = None,
    seed: int = 1,
    duration: float | None = None,
    dt: float | None = None,
    progress: Callable[[float], None] | None = None,
    command: Sequence[str] | None = None,
    log_format: str = "log",
    secoc_key: str | Path | bytes | None = None,
    control: str | None = None,
    driver: str | None = None,
    diag_script: str | Path | None = None,
    uds_session: Callable[[Any, Any], None] | None = None,
    uds_session_start_s: float = 0.5,
    bus: str = "virtual",
) -> SimulationResult:
    """Run plant and TCU in closed loop in simulated time on a python-can virtual bus
    (or the lock-step lane, ``bus="lockstep"``: the same bytes, faster).

    ``cycle``         a built-in drive cycle name (``manhattan_bus``, ``cbd_bus``,
                      ``nycc``, ``new_york_bus``), a CSV path (``time_s,speed_kmh``) or
                      arrays: a mapping ``{"time_s": ..., "speed_kmh": ...}`` (a dict, a
                      pandas DataFrame, a numpy structured array) or a tuple
                      ``(time_s, speed_kmh)``; followed by the driver model.  Default
                      ``manhattan_bus`` when no ``pedal`` is given.
    ``pedal``         instead of a cycle, an open-loop pedal trace: a CSV path
                      (``time_s,pedal_pct[,brake_pct]``) or arrays of those columns.
    ``mode``          ``auto`` (the classifier decides), ``sporty`` or ``economy`` (forced).
    ``probability``   fix the target probability p (0..1); None: the TCU's own.
    ``transmission``  ``cvt`` (with the TCU) or ``at`` (no TCU).
    ``tcu``           False: the CVT follows its own shift map (``--no-tcu``).
    ``vehicle``       a vehicle YAML path, or None / ``"table1"`` (the shipped bus).
    ``calibration``   a calibration YAML path (keys over the shipped calibration) or a
                      mapping of overrides (``{"pi": {"kp_q8": 256}}`` or
                      ``{"pi.kp_q8": 256}``); None: the shipped calibration.
    ``faults``        faults between plant and bus: strings ``KIND@START-END[:ARG]``
                      (as ``--fault``; docs/FAULTS.md) or ``Fault`` objects.
    ``seed``          seed of random faults.
    ``duration``      simulated seconds (default: the drive's length).
    ``dt``            plant step dividing 10 ms (default: the vehicle's, 0.001 s).
    ``progress``      called with the fraction done (0..1) during the run.
    ``command``       the command line to record in ``summary["run_command"]``
                      (``cvtbench sim`` passes its own); default: this call.
    ``log_format``    the bus log's format: ``log`` (candump -L), ``asc``, ``blf`` or
                      ``mf4`` (needs asammdf); timestamps are simulated time from
                      2000-01-01T00:00:00Z (:data:`tools.logio.recorder.SIM_EPOCH_S`).
    ``control``       ``coordinated`` (the TCU asks the engine for the pedal's power as
                      a torque, the ratio places its speed) or ``ratio-only`` (the
                      paper's set-up: the engine follows the pedal as its throttle, the
                      TCU sets the ratio only); None: the calibration's
                      (``engine_request.control_mode``; shipped: coordinated).
    ``driver``        the cycle follower's driving style: ``calm``, ``normal`` or
                      ``aggressive`` (docs/DRIVERS.md: how fast and how far it presses);
                      None: ``normal``, the follower as it always was.  Not with ``pedal``.
    ``secoc_key``     authenticate TCU_Command and the plant's frames (SecOC-style
                      AES-CMAC, docs/SECURITY.md): a key file's path (``--secoc-key``)
                      or the 16 key bytes; needs the ``secoc`` extra (cryptography).
    ``diag_script``   a UDS tester on the bus, requests at given simulated times
                      (a file of ``TIME HEX`` lines, :mod:`tools.sim.diag_script`);
                      the exchanges in ``diag_exchanges`` and ``diag.csv``.
    ``uds_session``   udsoncan's own client as the tester, lock-step with simulated
                      time: ``fn(client, tester)`` is called from ``uds_session_start_s``
                      on with an opened ``udsoncan.client.Client``; each wait for a
                      response (and ``tester.sleep(s)``) lets the loop run on
                      (:mod:`tools.sim.uds_client`); its exceptions end the run.
                      Not with ``diag_script``.
    ``bus``           the lane that carries the frames: ``virtual`` (python-can's virtual
                      bus, the default) or ``lockstep`` (handed from node to node
                      directly, no ``can.Message`` per frame): the same bus log,
                      signals and summary (``bus`` and the timing keys apart).

    Bad arguments raise :class:`cvtbase.errors.InputError` naming the argument.
    """
    # start-up: the TCU's step and the SIL only when a run starts, not for
    # `import cvtbench`, nor the recorder below
    from ecu.node import MODE_CODES
    from tools.sim.sil import SilConfig, run_sil

    given = {k: v for k, v in (("cycle", cycle), ("pedal", pedal), ("mode", mode),
                               ("probability", probability), ("transmission", transmission),
                               ("tcu", tcu), ("vehicle", vehicle),
                               ("calibration", calibration), ("faults", faults),
                               ("seed", seed), ("duration", duration), ("dt", dt),
                               ("log_format", log_format), ("control", control), ("driver", driver),
                               ("secoc_key", None if secoc_key is None else
                                "<bytes>" if isinstance(secoc_key, bytes) else str(secoc_key)),
                               ("diag_script", None if diag_script is None else str(diag_script)),
                               ("bus", bus))
             if v is not None and v != DEFAULTS.get(k)}
    from tools.logio.recorder import LOG_FORMATS, check_log_format, log_name  # start-up

    if log_format not in LOG_FORMATS:
        raise InputError(f"log_format: expected one of {', '.join(LOG_FORMATS)}, "
                         f"got {log_format!r}")
    check_log_format(log_format)
    check_bus(bus)
    choices = check_choices(transmission, tcu, mode, probability, duration, dt)
    check_control(control)
    if control is not None and not choices.use_tcu:
        raise InputError("control is for the TCU, which this run does not have "
                         "(transmission 'at' or tcu=False: --transmission at, --no-tcu)")
    if calibration is not None and not choices.use_tcu:
        raise InputError("calibration is for the TCU, which this run does not have "
                         "(transmission 'at' or tcu=False: --transmission at, --no-tcu)")
    params, vehicle_record, vehicle_file = vehicle_choice(vehicle)
    drive = resolve_drive(cycle, pedal, params, DEFAULT_CYCLE, driver)
    cal, cal_record, cal_file = (resolve_calibration(calibration, params, control) if choices.use_tcu
                                 else (None, None, None))
    injector, fault_texts = resolve_faults(
        faults, seed, choices.duration if choices.duration is not None
        else drive.driver.duration_s)
    script: tuple[Any, ...] = ()
    if diag_script is not None:
        from tools.sim.diag_script import read_diag_script  # start-up: with a script only

        if not choices.use_tcu:
            raise InputError("diag_script talks to the TCU, which this run does not have")
        script = read_diag_script(diag_script)
    if uds_session is not None:
        if not choices.use_tcu:
            raise InputError("uds_session talks to the TCU, which this run does not have")
        if diag_script is not None:
            raise InputError("uds_session and diag_script: one tester at a time")
        if not callable(uds_session):
            raise InputError("uds_session: a function (client, tester) expected")
    key = None
    if secoc_key is not None:  # the key and the package checked before any work
        if isinstance(secoc_key, bytes):
            if len(secoc_key) != KEY_BYTES:
                raise InputError(f"secoc_key: expected {KEY_BYTES} bytes, got {len(secoc_key)}")
            key = secoc_key
        else:
            key = load_key(secoc_key)
        SecOc(key, default_codec())
    config = SilConfig(
        transmission=choices.transmission,
        use_tcu=choices.use_tcu,
        force_mode=MODE_CODES[choices.mode],
        probability_raw=-1 if choices.probability is None else round(choices.probability * 1000),
        duration_s=choices.duration,
        dt_s=choices.dt,
        secoc_key=key,
        diag_script=script,
        uds_session=uds_session,
        uds_session_start_s=uds_session_start_s,
        vehicle_name=str(vehicle_record.get("name") or "table1"),
        bus=bus,
    )
    # load the compiled kernels (numba's cache) outside the timed run: a 0.5 s run on
    # copies, so real_time_factor is the loop's own
    run_sil(params, copy.deepcopy(drive.driver), cal,
            dataclasses.replace(config, duration_s=0.5, record_signals=False, diag_script=(),
                                uds_session=None))
    resize = getattr(progress, "resize", None)
    if callable(resize):  # a bar in simulated seconds (cvtbench sim's)
        resize(choices.duration if choices.duration is not None else drive.driver.duration_s)
    log_dir = Path(tempfile.mkdtemp(prefix="cvtbench-sim-"))
    try:
        wall_start = time.perf_counter()
        result = run_sil(params, drive.driver, cal, config, log_path=log_dir / log_name(log_format),
                         progress=progress, frame_filter=injector)
        wall_s = time.perf_counter() - wall_start
    except BaseException:
        shutil.rmtree(log_dir, ignore_errors=True)
        raise
    summary = sil_summary(result, params, drive.cycle)
    summary["force_mode"] = config.force_mode
    summary["probability_raw"] = config.probability_raw
    summary["secoc"] = key is not None
    summary["bus"] = bus
    if injector is not None:  # what the injector did, by kind asked (frames or, drop: lost)
        for kind in sorted({fault.kind for fault in injector.faults}):
            summary[f"faults_injected_{kind}"] = injector.counts[kind]
    summary["wall_time_s"] = wall_s
    summary["real_time_factor"] = summary["duration_s"] / wall_s if wall_s > 0 else None
    intervals = None
    if drive.cycle is not None:
        intervals = cannot_follow_intervals(result.columns, drive.cycle,
                                            params.driver.full_pedal_pct)
        summary["cannot_follow_intervals"] = len(intervals)
    # what the run was, as flat keys (SPEC contract 3: summary.json is flat); the
    # complete calibration goes into calibration.yaml beside it, hashed here
    cal_text = calibration_yaml(cal_record["values"]) if cal_record is not None else None
    summary.update(run_keys(
        shlex.join(command) if command is not None else api_call("simulate", given),
        drive.record, vehicle_record, cal_record, cal_text, choices.transmission,
        choices.use_tcu, choices.mode, choices.probability, fault_texts, seed,
        choices.duration, config.dt_s if config.dt_s is not None else params.sim.dt_s,
        driver_record(drive)))
    inputs = [p for p in (drive.path if drive.record.get("builtin") is False else None,
                          vehicle_file, cal_file) if p is not None]
    return SimulationResult(result.columns, json_clean(summary), log_dir, intervals,
                            choices.use_tcu, inputs,
                            cal_record["values"] if cal_record is not None else None, cal_text,
                            log_format, ratio_limits(params, cal, choices),
                            (params.engine, cal) if choices.use_tcu else None,
                            result.tcu.dtc.as_json() if result.tcu is not None else None,
                            result.diag)


#: the defaults of :func:`simulate` (not repeated in the recorded call)
DEFAULTS: dict[str, Any] = {"mode": "auto", "transmission": "cvt", "tcu": True, "seed": 1,
                            "log_format": "log", "bus": "virtual"}


def ratio_limits(params: Any, calibration: Any, choices: Any) -> tuple[float, float] | None:
    """The ratio range drawn on the ratio panels: the TCU's (calibration ``ratio``)
    with the TCU, the CVT's own without it, none for the AT."""
    if choices.transmission != "cvt":
        return None
    if choices.use_tcu and calibration is not None:
        return calibration.ratio.min_raw / 1000.0, calibration.ratio.max_raw / 1000.0
    return float(params.cvt.ratio_min), float(params.cvt.ratio_max)


def _plots(out: OutputDir, columns: dict[str, np.ndarray], use_tcu: bool, info: Any = None,
           limits: tuple[float, float] | None = None,
           engine_map: tuple[Any, Any] | None = None) -> None:
    # start-up: the plots' modules only when plots are drawn
    from tools.report.run_plots import write_run_plots

    write_run_plots(out, columns, use_tcu, info, limits, engine_map, who="sim")
