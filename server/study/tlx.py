"""NASA Task Load Index: six subscales on 0-100, the raw score and the optional weighted one.

Raw TLX is the mean of the six ratings. The weighted form asks 15 pairwise comparisons
("which contributed more to your workload?"), one per pair of subscales; a subscale's weight
is how often it was chosen (0-5, summing to 15), and the weighted score is
sum(weight x rating) / 15. Performance is rated from 0 (perfect) to 100 (failure), so on
every subscale a higher number means more workload.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

SUBSCALES = ("mental", "physical", "temporal", "performance", "effort", "frustration")
PAIRS: tuple[tuple[str, str], ...] = tuple(itertools.combinations(SUBSCALES, 2))
SCALE_MAX = 100.0


class TlxError(ValueError):
    """An answer that is not a complete, in-range NASA-TLX."""


def weights_from_choices(choices: Sequence[str]) -> dict[str, int]:
    """Weights from the 15 pairwise choices, given in ``PAIRS`` order (the chosen subscale each)."""
    if len(choices) != len(PAIRS):
        raise TlxError(f"the weighted TLX needs {len(PAIRS)} pairwise choices, got {len(choices)}")
    weights = dict.fromkeys(SUBSCALES, 0)
    for pair, chosen in zip(PAIRS, choices, strict=True):
        if chosen not in pair:
            raise TlxError(f"choice {chosen!r} is not one of the pair {pair}")
        weights[chosen] += 1
    return weights


@dataclass(frozen=True)
class TlxAnswer:
    """One questionnaire: ratings 0-100 per subscale, and weights if the pairs were asked."""

    scores: Mapping[str, float]
    weights: Mapping[str, int] | None = None

    def __post_init__(self) -> None:
        if set(self.scores) != set(SUBSCALES):
            raise TlxError(f"TLX ratings must be exactly {', '.join(SUBSCALES)}")
        for name, value in self.scores.items():
            if not 0.0 <= float(value) <= SCALE_MAX:
                raise TlxError(f"{name} = {value} is outside 0-{SCALE_MAX:g}")
        if self.weights is not None:
            if set(self.weights) != set(SUBSCALES) or sum(self.weights.values()) != len(PAIRS):
                raise TlxError(f"TLX weights must cover every subscale and sum to {len(PAIRS)}")
            if any(not 0 <= w <= len(SUBSCALES) - 1 for w in self.weights.values()):
                raise TlxError(f"a TLX weight lies in 0-{len(SUBSCALES) - 1}")

    @property
    def raw(self) -> float:
        """Raw TLX: the mean of the six ratings."""
        return sum(float(self.scores[k]) for k in SUBSCALES) / len(SUBSCALES)

    @property
    def weighted(self) -> float | None:
        """Weighted TLX, or None without the pairwise comparisons."""
        if self.weights is None:
            return None
        return sum(float(self.scores[k]) * self.weights[k] for k in SUBSCALES) / len(PAIRS)
