"""Where a DQN step's time goes (the chapter "Tuning the DQN", section "What a step costs"), and
how a search's trials per hour grow with its workers (section "Many workers, many machines").

Reads ``step_times.json``, written by ``benchmarks/bench_step.py --compile --cuts --save`` (and
``--levers`` for :data:`LEVER_PRESET`), one CPU: for each measured preset, the microseconds
per environment step of each part of ``train_dqn``'s loop, with PyTorch's defaults and as
``train_dqn`` runs it; each cut tried, before and after, on the same network and batches; the
update with and without ``torch.compile``; and the whole loop for other widths and
gradient-step periods. Timings are of one machine on one day, so the page quotes them as
that, and says only what held on every preset measured. ``tune_scaling.json``, written by
``benchmarks/bench_tune.py --scaling``, holds the trials per hour of one search with 1 and 2
workers.
"""

from __future__ import annotations

import json

import numpy as np

from tutorial_lib.experiments import CHECKPOINT_DIR
from tutorial_lib.experiments.runs import shipped_path

__all__ = [
    "GROUPS",
    "LEVER_PRESET",
    "SCALING_FILE",
    "STEP_PRESETS",
    "STEP_TIMES_FILE",
    "load_scaling",
    "load_step_times",
    "plot_step_cost",
    "scaling_numbers",
    "step_numbers",
]

#: Seconds per step, part by part (``benchmarks/bench_step.py --save``).
STEP_TIMES_FILE = CHECKPOINT_DIR / "step_times.json"

#: Trials per hour for 1 and 2 workers (``benchmarks/bench_tune.py --scaling``).
SCALING_FILE = CHECKPOINT_DIR / "tune_scaling.json"

#: The presets measured, cheapest step first.
STEP_PRESETS = ("TUNED", "STABLE", "SEARCHED")

#: The preset whose widths and gradient-step periods ``--levers`` varies.
LEVER_PRESET = "STABLE"

#: The loop's parts (``bench_step.py``'s names), gathered into what the figure stacks.
GROUPS = {
    "acting": ("act: epsilon and greedy forward",),
    "the environment": ("env.step", "env.reset"),
    "memory and sampling": ("n-step queue and memories", "update: sample a batch"),
    "forward passes and loss": (
        "update: targets (target net forward)",
        "update: online forward and loss",
    ),
    "backward": ("update: zero_grad and backward",),
    "gradient clipping": ("update: clip_grad_norm_",),
    "Adam": ("update: Adam step",),
    "the rest": ("update: loss.item and schedule", "target copy (load_state_dict)"),
}


def load_step_times(path=STEP_TIMES_FILE):
    """The shipped measurements of ``benchmarks/bench_step.py --save``, as a dict (a missing
    file names the script: :func:`~tutorial_lib.experiments.runs.shipped_path`)."""
    return json.loads(shipped_path(path, "bench_step.py").read_text())


def _grouped(parts):
    """Microseconds per step of each of :data:`GROUPS`, from a ``{part: us}`` dict."""
    return {group: sum(parts[name] for name in names) for group, names in GROUPS.items()}


def _cut(times, part, before):
    """The cut of ``part`` whose "before" is ``before``, from a preset's measurements."""
    return next(c for c in times["cuts"] if c["part"] == part and c["before"] == before)


def plot_step_cost(times):
    """Two panels: each preset's step, part by part, with PyTorch's defaults and as
    ``train_dqn`` runs it; and :data:`LEVER_PRESET`'s step against width, for a gradient step
    every environment step and every fourth."""
    import matplotlib.pyplot as plt

    figure, (parts_axis, lever_axis) = plt.subplots(
        1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.6, 1]}
    )
    labels, rows = [], []
    for preset in STEP_PRESETS:
        measured = times["presets"][preset]["parts"]
        for key, name in (("before", "defaults"), ("after", "train_dqn")):
            labels.append(f"{preset}, {name}")
            rows.append(_grouped(measured[key]))
    positions = np.arange(len(rows))[::-1]
    left = np.zeros(len(rows))
    colours = plt.get_cmap("tab10").colors[: len(GROUPS)]
    for colour, group in zip(colours, GROUPS, strict=True):
        widths = np.array([row[group] for row in rows])
        parts_axis.barh(positions, widths, left=left, color=colour, label=group)
        left += widths
    parts_axis.set_yticks(positions, labels)
    parts_axis.set_xlabel("microseconds per environment step (one CPU)")
    parts_axis.set_title("Where a step's time goes")
    parts_axis.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=4)
    levers = times["presets"][LEVER_PRESET]["levers"]
    for every, marker in ((1, "o"), (4, "s")):
        chosen = [lever for lever in levers if lever["train_every"] == every]
        widths = [lever["hidden"][0] for lever in chosen]
        costs = [lever["us_per_step"] for lever in chosen]
        lever_axis.plot(widths, costs, marker=marker, label=f"a gradient step every {every}")
    lever_axis.set_xscale("log", base=2)
    lever_axis.set_xticks([64, 128, 256], ["64", "128", "256"])
    lever_axis.set_ylim(bottom=0)
    lever_axis.set_xlabel("units in each of the two hidden layers")
    lever_axis.set_ylabel("microseconds per environment step")
    lever_axis.set_title(f"{LEVER_PRESET} with another width or period")
    lever_axis.legend(fontsize=8)
    figure.tight_layout()
    return figure


def step_numbers(times, prefix="tuning_steps"):
    """Glued numbers: each preset's step, its update's share and Adam's saving; the largest
    saving of a cut left out; ``torch.compile``'s update against the plain one; the levers."""
    numbers = {f"{prefix}_date": times["date"], f"{prefix}_torch": times["torch"]}
    left_out, compile_ratios = [], []
    for preset in STEP_PRESETS:
        measured = times["presets"][preset]
        after, before = measured["parts"]["after"], measured["parts"]["before"]
        key = f"{prefix}_{preset.lower()}"
        numbers[f"{key}_us"] = float(measured["train_dqn_us_per_step"])
        numbers[f"{key}_before_us"] = float(sum(before.values()))
        numbers[f"{key}_after_us"] = float(sum(after.values()))
        update = sum(us for name, us in after.items() if name.startswith("update:"))
        numbers[f"{key}_update_share"] = float(update / sum(after.values()))
        adam = _cut(measured, "Adam step", "for-loop (default)")
        numbers[f"{key}_adam_before_us"] = float(adam["us_before"])
        numbers[f"{key}_adam_after_us"] = float(adam["us_after"])
        left_out += [c["saves_us_per_step"] / measured["train_dqn_us_per_step"]
                     for c in measured["cuts"] if not c["in_train_dqn"]]  # fmt: skip
        plain, compiled = (measured["compile"][k]["us_per_update"] for k in ("plain", "compiled"))
        compile_ratios.append(compiled / plain)
        numbers[f"{key}_compile_first_s"] = float(measured["compile"]["compiled"]["first_two_s"])
    numbers[f"{prefix}_left_out_max_share"] = float(max(left_out))
    numbers[f"{prefix}_compile_ratio_min"] = float(min(compile_ratios))
    numbers[f"{prefix}_compile_ratio_max"] = float(max(compile_ratios))
    targets = _cut(times["presets"]["STABLE"], "targets", "one transition at a time")
    numbers[f"{prefix}_targets_ratio"] = float(targets["us_before"] / targets["us_after"])
    levers = {(lever["hidden"][0], lever["train_every"]): lever["us_per_step"]
              for lever in times["presets"][LEVER_PRESET]["levers"]}  # fmt: skip
    numbers[f"{prefix}_every_ratio_128"] = float(levers[128, 1] / levers[128, 4])
    numbers[f"{prefix}_width_ratio_every_1"] = float(levers[256, 1] / levers[64, 1])
    numbers[f"{prefix}_width_ratio_every_4"] = float(levers[256, 4] / levers[64, 4])
    return numbers


def load_scaling(path=SCALING_FILE):
    """The scaling measurement of ``benchmarks/bench_tune.py --scaling`` (a missing file names
    the command: :func:`~tutorial_lib.experiments.runs.shipped_path`)."""
    return json.loads(shipped_path(path, "bench_tune.py --scaling").read_text())


def scaling_numbers(scaling):
    """Glued numbers: trials per hour with each worker count; the speed-ups of 2 and of the most."""
    rows = scaling["runs"]
    numbers = {f"tuning_per_hour_{r['workers']}": float(r["trials_per_hour"]) for r in rows}
    numbers["tuning_scaling_trials"] = int(rows[0]["trials"])
    numbers["tuning_scaling_cores"] = int(scaling["cores"])
    numbers["tuning_scaling_speedup"] = float(
        rows[-1]["trials_per_hour"] / rows[0]["trials_per_hour"]
    )
    numbers["tuning_scaling_speedup_2"] = float(
        rows[1]["trials_per_hour"] / rows[0]["trials_per_hour"]
    )
    numbers["tuning_scaling_max_workers"] = int(rows[-1]["workers"])
    numbers["tuning_per_hour_max"] = float(rows[-1]["trials_per_hour"])
    return numbers
