"""Counterbalanced order of conditions and tasks per participant.

``williams``: a Williams design, a Latin square balanced for first-order carryover. For an
even number of conditions n, the n rows of the square built from 0, 1, n-1, 2, n-2, ...
suffice; for an odd n (three here) the square and its mirror image are needed, 2n
sequences. Over a complete block every condition is in every position equally often and
every ordered pair of distinct conditions follows directly equally often. Within each
condition the tasks run in one of their orders, crossed with the condition sequences, so
a complete block is 2n x (task orders) participants (12 for C1-C3 x two tasks).

``random``: each participant's condition order and task order are shuffled by a generator
seeded with (seed, participant index); the seed is stored with the session.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np


def williams_sequences(n: int) -> list[list[int]]:
    """The Williams design's sequences of condition indices 0..n-1 (n rows if n is even, 2n if odd)."""
    if n < 1:
        raise ValueError("a design needs at least one condition")
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(c + shift) % n for c in first] for shift in range(n)]
    if n % 2:
        rows += [row[::-1] for row in rows]
    return rows


def block_size(n_conditions: int, n_tasks: int) -> int:
    """Participants in a complete block of the Williams design crossed with the task orders."""
    return len(williams_sequences(n_conditions)) * len(list(itertools.permutations(range(n_tasks))))


def plan_order(
    index: int, conditions: Sequence[str], tasks: Sequence[str], design: str, seed: int
) -> list[tuple[str, str]]:
    """Participant ``index``'s planned (condition, task) steps: every condition, each with every task."""
    task_orders = list(itertools.permutations(tasks))
    if design == "williams":
        sequences = williams_sequences(len(conditions))
        order = [conditions[i] for i in sequences[index % len(sequences)]]
        task_order = task_orders[(index // len(sequences)) % len(task_orders)]
    elif design == "random":
        rng = np.random.default_rng([seed, index])
        order = [conditions[i] for i in rng.permutation(len(conditions))]
        task_order = tuple(tasks[i] for i in rng.permutation(len(tasks)))
    else:
        raise ValueError(f"design must be 'williams' or 'random', not {design!r}")
    return [(c, t) for c in order for t in task_order]
