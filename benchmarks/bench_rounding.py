"""How far other CPU kernels can move the shipped swing network's evaluation.

``tests/test_swing.py::test_the_shipped_network_scores_what_the_runs_file_says`` compares the
shipped network's greedy evaluation (five 60 s episodes from seed 1000) with the runs file
within a band; its docstring states the band's false-failure rate on another machine from the
figures this script prints. Another processor's kernels round the network's Q-values a little
differently, and a greedy action whose two best Q-values nearly tie can then flip. To see what
that does, every Q-value is multiplied by ``1 + relative * N(0, 1)`` (a new draw at every
step) and the evaluation repeated; ``1e-6`` is about what torch's CPU kernels differ by on a
network this size, ``1e-5`` and ``1e-4`` ten and a hundred times that.

Usage: ``python benchmarks/bench_rounding.py [--trials 150]`` (about 4 minutes per level).
``--start 20000 --seeds 0 1 2 3`` does the same for every seed's shipped network
(``swing_dqn_seed_<seed>.pt``) on the first five held-out starts, the replay of
``tests/test_swing.py::test_every_seeds_network_replays_its_held_out_scores``; with
``--stem swing_tuned`` for the searched recipe's networks (``swing_tuned_seed_<seed>.pt``), the
replay of ``tests/test_experiments_swing_tuned.py``.
"""

import argparse

import numpy as np
import torch
from torch import nn

from tutorial_lib.dqn import greedy_policy, load_checkpoint
from tutorial_lib.experiments import CHECKPOINT_DIR
from tutorial_lib.swing import evaluate_swing


class NoisyQ(nn.Module):
    """``network``'s Q-values, each multiplied by ``1 + relative * N(0, 1)``."""

    def __init__(self, network, relative, seed):
        super().__init__()
        self.network, self.relative = network, relative
        self.generator = torch.Generator().manual_seed(seed)

    def forward(self, obs):
        q = self.network(obs)
        return q * (1 + self.relative * torch.randn(q.shape, generator=self.generator))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=150)
    parser.add_argument("--levels", type=float, nargs="+", default=[1e-6, 1e-5, 1e-4])
    parser.add_argument("--start", type=int, default=1000, help="the first of the five starts")
    parser.add_argument(
        "--seeds", type=int, nargs="*", help="every seed's network instead of swing_dqn.pt"
    )
    parser.add_argument(
        "--stem", default="swing_dqn", help="with --seeds: the networks <stem>_seed_<seed>.pt"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    files = (
        ["swing_dqn.pt"]
        if args.seeds is None
        else [f"{args.stem}_seed_{seed}.pt" for seed in args.seeds]
    )
    for name in files:
        network, _, _ = load_checkpoint(CHECKPOINT_DIR / name)
        report(name, network, args.start, args.trials, args.levels)


def report(name, network, start, trials, levels):
    """Print how far Q-value noise moves ``network``'s means over five starts from ``start``."""
    base = evaluate_swing(greedy_policy(network), 5, start)
    print(f"{name}, unperturbed: mean peak rope angle {base['peak_rope_deg'].mean():.3f} deg, "
          f"per start {base['peak_rope_deg'].round(2)}")  # fmt: skip
    for relative in levels:
        runs = [
            evaluate_swing(greedy_policy(NoisyQ(network, relative, 1000 + k)), 5, start)
            for k in range(trials)
        ]
        for measure in ("peak_rope_deg", "com_deg"):
            scores = np.array([run[measure] for run in runs])
            means, unperturbed = scores.mean(axis=1), base[measure]
            print(
                f"relative noise {relative:g}, {measure}: mean over the starts {means.mean():.3f} "
                f"deg, standard deviation {means.std():.3f}, furthest from unperturbed "
                f"{np.abs(means - unperturbed.mean()).max():.3f}; starts unchanged "
                f"{(scores == unperturbed).mean():.0%}",
                flush=True,
            )


if __name__ == "__main__":
    main()
