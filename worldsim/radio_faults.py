"""The radio's switchable faults: what a medium can be switched to, and the mechanisms with a state of their own.

:class:`RadioFaults` is the setting (loss, duplication, corruption, delay and jitter, burst loss, partitions) a step
driver may put in force between two steps; it checks its values and draws nothing. Beside it the pieces of the
faults that are more than one draw: the partitions as bit masks (:func:`cut_masks`), the Gilbert-Elliott chain
of every directed link (:class:`BurstChains`) and the corruption of one byte (:func:`flip_one_byte`). The order
the medium applies them in, per receiver, is :class:`worldsim.radio.RadioMedium`'s.

Theory of operation (burst loss): a Gilbert-Elliott chain per directed link (sender, receiver), a link's fade. It
starts good and steps once per frame offered on that link; a frame is lost while the link is bad. Good -> bad
with probability ``P / (L (1 - P))``, bad -> good with ``1 / L``: the stationary share of frames lost is
``P = burst_probability`` and a burst lasts ``L = burst_length`` frames on average (so ``P <= L / (L + 1)``).
"""

from __future__ import annotations

import random
from collections.abc import Iterable
from dataclasses import dataclass

from base.errors import SwarmfwError
from worldsim.params import RadioParams


@dataclass(frozen=True, slots=True)
class RadioFaults:
    """The medium's switchable faults: what a step driver may turn on or off between two steps.

    The fields mean what the fields of the same names in :class:`worldsim.params.RadioParams` mean, except
    ``partitions``: cuts, each a set of ids (the station is 0) that hears nobody outside it and is heard by nobody
    outside it; several cuts may overlap. RadioParams' disjoint groups are the same cuts.
    """

    loss_probability: float = 0.0
    duplicate_probability: float = 0.0
    corrupt_probability: float = 0.0
    delay_probability: float = 0.0
    delay_ticks: int = 1
    delay_jitter_ticks: int = 0
    burst_probability: float = 0.0
    burst_length: float = 10.0
    partitions: tuple[frozenset[int], ...] = ()

    def __post_init__(self) -> None:
        RadioParams.check_faults(self)
        if any(agent_id < 0 for cut in self.partitions for agent_id in cut):
            raise SwarmfwError(f"RadioFaults.partitions = {self.partitions!r}: must be sets of ids >= 0")

    @classmethod
    def of(cls, params: RadioParams) -> RadioFaults:
        """The whole-run faults of ``params``."""
        return cls(
            params.loss_probability,
            params.duplicate_probability,
            params.corrupt_probability,
            params.delay_probability,
            params.delay_ticks,
            params.delay_jitter_ticks,
            params.burst_probability,
            params.burst_length,
            tuple(frozenset(group) for group in params.partitions),
        )

    @property
    def on(self) -> bool:
        """True when any fault or partition is switched on."""
        return bool(
            self.loss_probability
            or self.duplicate_probability
            or self.corrupt_probability
            or self.delay_probability
            or self.burst_probability
            or self.partitions
        )

    @property
    def burst_enter_probability(self) -> float:
        """Per frame on a good link: the chance it turns bad, ``P / (L (1 - P))`` (0 when burst loss is off)."""
        share, length = self.burst_probability, self.burst_length
        return min(1.0, share / (length * (1.0 - share))) if share else 0.0

    @property
    def burst_exit_probability(self) -> float:
        """Per frame on a bad link: the chance it turns good again, ``1 / L``."""
        return 1.0 / self.burst_length


def cut_masks(partitions: Iterable[frozenset[int]]) -> dict[int, int]:
    """Each id in some cut -> the bit mask of the cuts it is in (ids in none: 0). A frame crosses a cut exactly
    when the masks of its sender and receiver differ."""
    masks: dict[int, int] = {}
    for bit, cut in enumerate(partitions):
        for agent_id in cut:
            masks[agent_id] = masks.get(agent_id, 0) | 1 << bit
    return masks


class BurstChains:
    """The Gilbert-Elliott chain of every directed link (module docstring); only the bad links are kept."""

    __slots__ = ("_enter", "_exit", "_faded", "_rng")

    def __init__(self, rng: random.Random) -> None:
        self._rng = rng
        self._faded: set[tuple[int, int]] = set()  # the directed links (sender, receiver) in a burst
        self._enter = self._exit = 0.0

    def set_faults(self, faults: RadioFaults) -> None:
        """Step the chains with the probabilities of ``faults`` from now on; burst loss off heals every link."""
        self._enter = faults.burst_enter_probability
        self._exit = faults.burst_exit_probability
        if not faults.burst_probability:
            self._faded.clear()

    def lost(self, link: tuple[int, int]) -> bool:
        """Step the link's chain by one frame (one draw): True when the frame falls in a burst."""
        faded = self._faded
        if link in faded:
            if self._rng.random() < self._exit:
                faded.discard(link)
                return False
            return True
        if self._rng.random() < self._enter:
            faded.add(link)
            return True
        return False


def flip_one_byte(payload: bytes, rng: random.Random) -> bytes:
    """``payload`` with one byte, drawn at random, XORed with a random non-zero value (two draws)."""
    data = bytearray(payload)
    data[rng.randrange(len(data))] ^= rng.randrange(1, 256)
    return bytes(data)
