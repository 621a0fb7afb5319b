"""``replay_mismatch.png`` of ``cvtbench replay``, in the common style
(:mod:`tools.report.plots_style`): per mismatching signal, recorded vs
replayed on one panel and their difference (replayed - recorded, with the
tolerance band) on the panel under it, so a difference far below the
signal's own range (0.019 on a ratio of 4) is as visible as a large one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tools.report import plots_style as st


def plot_mismatch(path: Path | None, result: Any, title: str = "replay") -> Any:
    """Recorded vs replayed and their difference for each signal of ``result``
    (:class:`tools.analysis.replay.ReplayResult`) that does not agree; returns the Figure."""
    bad = [d for d in result.diffs if not d.agrees]
    fig, axes = st.figure(2 * len(bad), height=1.6,
                          height_ratios=[1.3, 0.9] * len(bad))
    notes = []
    for i, d in enumerate(bad):
        ax, ax_diff = axes[2 * i, 0], axes[2 * i + 1, 0]
        t = np.asarray(result.time_s[d.signal], dtype=float)
        rec = np.asarray(result.recorded[d.signal], dtype=float)
        rep = np.asarray(result.replayed[d.signal], dtype=float)
        ax.plot(t, rec, **st.ACTUAL, label="recorded")
        ax.plot(t, rep, **st.TARGET, label="replayed")
        ax.set_ylabel(d.signal, fontsize=8)
        ax.set_title(f"{d.signal}: {d.mismatches} of {d.compared} frames off, max |diff| "
                     f"{d.max_abs_diff:.4g} (tolerance {d.tolerance:.4g})", loc="left", fontsize=9)
        diff = rep - rec
        ax_diff.plot(t, diff, color="tab:red", lw=1.0, label="replayed - recorded")
        ax_diff.axhline(0.0, color="0.3", lw=0.6)
        if d.tolerance > 0:
            ax_diff.axhspan(-d.tolerance, d.tolerance, color="0.5", alpha=0.15, lw=0,
                            label="tolerance")
        if d.first_mismatch_s is not None:
            for a in (ax, ax_diff):
                a.axvline(d.first_mismatch_s, color="tab:red", lw=0.8, ls=":",
                          label="first mismatch" if a is ax_diff else "_nolegend_")
        ax_diff.set_ylabel("difference", fontsize=8)
        st.legend_outside(ax)
        st.legend_outside(ax_diff)
        notes.append(f"{d.signal} first differs at {d.first_mismatch_s:.3f} s"
                     if d.first_mismatch_s is not None else f"{d.signal} differs")
    axes[-1, 0].set_xlabel("time [s] from the log's start")
    return st.finish(fig, path, title + f": {len(bad)} signal(s) differ",
                     ["; ".join(notes)])
