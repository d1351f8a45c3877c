"""Figures and CSV export of simulation results (matplotlib, Agg backend)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from acm_design.errors import InputError


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"figure.dpi": 110, "savefig.dpi": 110, "font.size": 9})
    return plt


def _open_for_writing(path) -> Path:
    path = Path(path)
    if not path.parent.exists():
        raise InputError(f"cannot write {path}: folder {path.parent} does not exist")
    return path


def write_csv(result, path) -> Path:
    """Every step's signals of a run as CSV (one column per signal entry)."""
    path = _open_for_writing(path)
    names, rows = [], []
    for key, values in result.signals.items():
        for i in range(values.shape[0]):
            names.append(key if values.shape[0] == 1 else f"{key}{i + 1}")
            rows.append(values[i])
    data = np.vstack(rows).T
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        for line in data:
            writer.writerow([f"{x + 0.0:.10g}" for x in line])
    return path


def plot_run(result, path) -> Path:
    """Hand error, joint position errors [deg] and parameter estimates of one run."""
    path = _open_for_writing(path)
    plt = _pyplot()
    sig = result.signals
    t = sig["t"][0]
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    axes[0].plot(t, sig["hand_error"][0], color="C3")
    axes[0].set_ylabel("hand error $P_e$ [mm]")
    for i in range(sig["e"].shape[0]):
        axes[1].plot(t, np.degrees(sig["e"][i]), label=f"joint {i + 1}")
    axes[1].set_ylabel("position error e [deg]")
    axes[1].legend(loc="upper right", fontsize=8)
    for i in range(sig["theta_hat"].shape[0]):
        axes[2].plot(t, sig["theta_hat"][i], label=rf"$\hat\theta_{i + 1}$")
    axes[2].set_ylabel(r"estimate $\hat\theta$")
    axes[2].set_xlabel("time t [s]")
    axes[2].legend(loc="upper right", fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{result.name} ({result.status}, delay mode {result.delay_mode})")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
