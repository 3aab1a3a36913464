"""Make the reproduction figures of docs/reproduction.md (needs matplotlib: pip install matplotlib).

    python docs/make_figures.py [--seeds N]

Runs the paper's use cases with covmj and writes docs/figures/*.png and docs/figures/results.json: a few
seeds, for a quick look. The study at the paper's counts, both methods, is docs/make_reproduction.py.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import covmj
from covmj.experiments.stats import envelope

HERE = Path(__file__).resolve().parent / "figures"


def ratio_series(result) -> tuple[np.ndarray, np.ndarray]:
    return result.series["t"], result.series["cost"] / result.series["bound"]


def band(ax, t, runs, label, color) -> None:
    # 95 % Student-t envelope on the mean (with 4 seeds, 1.96 SD/sqrt(n) would be 1.6 times too narrow).
    mean, low, high = envelope(np.asarray(runs))
    ax.plot(t, mean, color=color, label=label)
    ax.fill_between(t, low, high, color=color, alpha=0.25, lw=0)


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    HERE.mkdir(exist_ok=True)
    results: dict = {}

    # Recharging (paper Fig. 3e-f): coverage cost and collisions with and without avoidance.
    fig, ax = plt.subplots(figsize=(6, 3.2))
    scenario = covmj.load_scenario("recharging")
    for avoidance, color in ((True, "tab:blue"), (False, "tab:red")):
        curves, collisions, recharges = [], [], []
        for seed in range(args.seeds):
            r = covmj.run(scenario, seed=seed, avoidance=avoidance)
            t, ratio = ratio_series(r)
            curves.append(ratio)
            collisions.append(r.summary["collisions"]["total"])
            recharges.append(sum(r.summary["metrics"]["recharges"]))
        label = "with ORCA" if avoidance else "no avoidance"
        band(ax, t, curves, f"{label}: {np.mean(collisions):.1f} collisions/run", color)
        results[f"recharging_{'orca' if avoidance else 'none'}"] = {
            "collisions_per_run": collisions, "recharges_per_run": recharges,
            "ratio_final_mean": float(np.mean([c[-1] for c in curves]))}
    ax.set(xlabel="time (s)", ylabel="H / hexagon bound", ylim=(1.0, 3.0), title="Recharging, 4 Khepera III")
    ax.legend(frameon=False)
    fig.tight_layout()
    fig.savefig(HERE / "recharging_cost.png", dpi=120)

    # Perturbation (paper Fig. 5): coverage cost per time for cases (i)-(vi).
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2), sharey=True)
    pairs = (("i", "ii"), ("iii", "iv"), ("v", "vi"))
    for ax, cases in zip(axes, pairs):
        for case, color in zip(cases, ("tab:blue", "tab:orange")):
            curves, collisions = [], []
            for seed in range(args.seeds):
                r = covmj.run(covmj.load_scenario("perturbation", case=case), seed=seed)
                t, ratio = ratio_series(r)
                curves.append(ratio)
                collisions.append(r.summary["collisions"]["total"])
            band(ax, t, curves, f"({case}): {np.mean(collisions):.1f} collisions/run", color)
            results[f"perturbation_{case}"] = {"collisions_per_run": collisions,
                                               "ratio_final_mean": float(np.mean([c[-1] for c in curves]))}
        ax.axvline(20.0, color="k", ls="-.", lw=0.8)
        ax.set(xlabel="time (s)", ylim=(1.0, 2.0))
        ax.legend(frameon=False)
    axes[0].set_ylabel("H / hexagon bound")
    fig.suptitle("Perturbation, 12 holonomic e-puck-sized robots (injection stops at 20 s)")
    fig.tight_layout()
    fig.savefig(HERE / "perturbation_cost.png", dpi=120)
    (HERE / "results.json").write_text(json.dumps(results, indent=2))
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
