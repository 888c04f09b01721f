"""Figures of plans and Monte Carlo reports with matplotlib (``pip install matplotlib``).

Drawing only: every number comes from :class:`~sensitivity_tubes.Plan` and
:class:`~sensitivity_tubes.MonteCarloReport`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Optional

from ._core import MonteCarloReport, Plan

__all__ = ["input_tubes", "peaks"]


def _figure(n: int, width: float, height: float):  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 3 if n > 4 else min(n, 2)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    cells = [axes[i // cols][i % cols] for i in range(rows * cols)]
    for ax in cells[n:]:
        ax.axis("off")
    return plt, fig, cells[:n]


def input_tubes(
    plan: Plan,
    limits: Sequence[float],
    path: str,
    title: str = "",
    unit: str = "Nm",
    names: Optional[Sequence[str]] = None,
) -> None:
    """Draw the input tubes ``u ± α`` (hyperbox, paper eq. 8) of every input against the
    limits ``±u_max`` to the image file ``path``; ``names``: the inputs' (an arm's joints)."""
    s = plan.sample()
    t, u, lo, hi = s["t"], s["u"], s["u_lower"], s["u_upper"]
    plt, fig, cells = _figure(u.shape[1], 4.2, 2.6)
    for j, ax in enumerate(cells):
        ax.fill_between(t, lo[:, j], hi[:, j], color="tab:blue", alpha=0.3, label="u ± α")
        ax.plot(t, u[:, j], color="tab:blue", lw=1.2, label="nominal u")
        ax.axhline(limits[j], color="tab:red", lw=1, ls="--", label="limit")
        ax.axhline(-limits[j], color="tab:red", lw=1, ls="--")
        ax.set_title(names[j] if names else f"input {j + 1}", fontsize=9)
        ax.set_xlabel("t (s)", fontsize=8)
        ax.set_ylabel(unit, fontsize=8)
    cells[0].legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def peaks(
    report: MonteCarloReport,
    plan: Plan,
    path: str,
    title: str = "",
    unit: str = "Nm",
    bins: Optional[int] = None,
    names: Optional[Sequence[str]] = None,
) -> None:
    """Histogram, per input, of the Monte Carlo draws' peaks ``max_t |u_i(t)|`` against the
    limit and the first-order worst case ``max_t (|u_i| + α_i)`` of the hyperbox tube."""
    pk = report.peaks
    s = plan.sample()
    bound = (abs(s["u"]) + (s["u_upper"] - s["u"])).max(axis=0)
    plt, fig, cells = _figure(pk.shape[1], 3.6, 2.4)
    for j, ax in enumerate(cells):
        column = pk[:, j]
        ax.hist(column[abs(column) < float("inf")], bins=bins or 30, color="tab:gray")
        ax.axvline(report.limits[j], color="tab:red", ls="--", lw=1, label="limit")
        ax.axvline(bound[j], color="tab:blue", lw=1, label="tube max(|u| + α)")
        ax.set_title(names[j] if names else f"input {j + 1}", fontsize=9)
        ax.set_xlabel(f"peak |u| ({unit})", fontsize=8)
    cells[0].legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
