"""Discretising an observation (the chapter "Q-tables").

A Q-table has one row per state, but CartPole's state is four real numbers. A
:class:`Discretizer` cuts each number into equal-width bins and numbers the
cells, one row of the table per cell; :func:`cartpole_discretizer` sets the bins
on the ranges CartPole really visits.
"""

import math

import numpy as np

from tutorial_lib._validate import check_positive_int
from tutorial_lib.errors import ArgumentError


class Discretizer:
    """Cut a continuous observation into equal-width bins and number the cells.

    Each dimension ``i`` is split into ``bins[i]`` equal bins between
    ``low[i]`` and ``high[i]``. Values outside the range fall into the first or
    last bin (they are clipped), so every observation has a cell. The cells
    are numbered in C order (the last dimension changes fastest), giving one
    row of the Q-table per cell.

    Args:
        low: lower edge of the binned range, one value per dimension.
        high: upper edge, one value per dimension, each ``> low``.
        bins: number of bins per dimension, each an integer ``>= 1``. One bin
            means the dimension is ignored.

    Raises:
        ValueError: if the lengths differ, a bin count is below 1 or a ``low``
            is not below its ``high``.

    Example:
        >>> d = Discretizer(low=[-1.0], high=[1.0], bins=[4])
        >>> d.index([0.1]), d.index([5.0])
        (2, 3)
    """

    def __init__(self, low, high, bins):
        low = np.asarray(low, dtype=float).reshape(-1)
        high = np.asarray(high, dtype=float).reshape(-1)
        bins_list = list(np.atleast_1d(bins))
        if not (len(low) == len(high) == len(bins_list)):
            raise ArgumentError(
                f"low, high and bins must have the same length, got "
                f"{len(low)}, {len(high)} and {len(bins_list)}"
            )
        self.bins = tuple(
            check_positive_int(f"bins[{i}]", _whole(b)) for i, b in enumerate(bins_list)
        )
        for i, (lo, hi) in enumerate(zip(low, high, strict=True)):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ArgumentError(f"low[{i}] must be finite and < high[{i}], got {lo} and {hi}")
        self.low = low
        self.high = high
        self._scale = np.asarray(self.bins, dtype=float) / (high - low)
        self._last = np.asarray(self.bins, dtype=np.int64) - 1
        # Strides turn per-dimension bin numbers into one flat row number.
        self._strides = np.array(
            [int(np.prod(self.bins[i + 1 :])) for i in range(len(self.bins))], dtype=np.int64
        )

    @property
    def n_dims(self):
        """Number of observation dimensions."""
        return len(self.bins)

    @property
    def n_states(self):
        """Number of cells, i.e. rows of the Q-table (the product of the bins)."""
        return int(np.prod(self.bins))

    @property
    def edges(self):
        """List of the bin edges of every dimension (``bins[i] + 1`` values each)."""
        return [
            np.linspace(lo, hi, b + 1)
            for lo, hi, b in zip(self.low, self.high, self.bins, strict=True)
        ]

    def bin_indices(self, observation):
        """Bin number of each dimension of one observation.

        Args:
            observation: array of shape ``(n_dims,)``.

        Returns:
            numpy int array of shape ``(n_dims,)``, entry ``i`` in ``[0, bins[i])``.

        Raises:
            ValueError: if the observation's shape is not ``(n_dims,)``.
        """
        obs = np.asarray(observation, dtype=float)
        if obs.shape != (self.n_dims,):
            raise ArgumentError(
                f"observation must have shape ({self.n_dims},), got shape {obs.shape}"
            )
        # Bin k covers [low + k*width, low + (k+1)*width); floor, then clip to the edge bins.
        idx = np.floor((obs - self.low) * self._scale).astype(np.int64)
        return np.minimum(np.maximum(idx, 0), self._last)  # (np.clip costs twice as much here)

    def index(self, observation):
        """Row of the Q-table for one observation.

        Args:
            observation: array of shape ``(n_dims,)``.

        Returns:
            int in ``[0, n_states)``.

        Raises:
            ValueError: if the observation's shape is not ``(n_dims,)``.
        """
        return int(self.bin_indices(observation) @ self._strides)

    def unravel(self, index):
        """Per-dimension bin numbers of a table row (inverse of :meth:`index`).

        Args:
            index: int in ``[0, n_states)``.

        Returns:
            tuple of ints, one bin number per dimension.
        """
        index = int(index)
        if not 0 <= index < self.n_states:
            raise ArgumentError(f"index must be in [0, {self.n_states - 1}], got {index}")
        return tuple(int(i) for i in np.unravel_index(index, self.bins))

    def centres(self, index):
        """Centre of the cell of a table row, in observation units.

        Args:
            index: int in ``[0, n_states)``.

        Returns:
            numpy array of shape ``(n_dims,)``: the middle of each dimension's bin.
        """
        bins = np.asarray(self.unravel(index), dtype=float)
        return self.low + (bins + 0.5) / self._scale

    def __repr__(self):
        return (
            f"Discretizer(low={self.low.tolist()}, high={self.high.tolist()}, "
            f"bins={list(self.bins)})"
        )


#: Degrees to radians, for the CartPole ranges below.
_DEG = math.pi / 180.0


def cartpole_discretizer(bins=(1, 1, 6, 12)):
    """A discretiser on CartPole's observation ranges that matter.

    The ranges are those the pole really visits before an episode ends:
    cart position +-2.4 (the termination bound), cart velocity +-0.5,
    pole angle +-12 degrees (the termination bound) and pole angular velocity
    +-50 degrees/s. Values outside fall into the edge bins.

    Args:
        bins: bins for (x, x_dot, theta, theta_dot). The default (1, 1, 6, 12)
            ignores the cart and cuts the angle 6 ways and the angular
            velocity 12 ways: 72 states.

    Returns:
        a :class:`Discretizer`.
    """
    low = [-2.4, -0.5, -12 * _DEG, -50 * _DEG]
    high = [2.4, 0.5, 12 * _DEG, 50 * _DEG]
    return Discretizer(low, high, bins)


def _whole(value):
    """``value`` as an int if it is a whole number (``6.0`` from a saved array), else as it is."""
    try:
        return int(value) if float(value) == int(value) else value
    except (TypeError, ValueError, OverflowError):  # not a number, NaN, infinity
        return value
