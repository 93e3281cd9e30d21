"""Which program compiled ahead may fly on after an overflow (apps/programs.holds): one with room for the load and
no capacity below the flight's current sizes, whose carry it takes padded, never cut."""

from __future__ import annotations

import dataclasses

import pytest

from swarm_sim.apps.programs import holds
from swarm_sim.config.scale import ScaleConfig


@pytest.mark.fast
def test_a_program_compiled_before_another_capacity_grew_does_not_hold_the_flight():
    current = ScaleConfig(partners=32, cell_capacity=128)
    grown_since = dataclasses.replace(ScaleConfig(), partners=8, cell_capacity=160)  # compiled while partners was 8
    roomier = dataclasses.replace(current, cell_capacity=160)
    assert not holds(grown_since, current, {"cell": 130})  # the H200's 10^5 crossing: partners compiled 8, called 32
    assert holds(roomier, current, {"cell": 130})
    assert not holds(roomier, current, {"cell": 170})  # no room for the load
    assert holds(current, current, {})
