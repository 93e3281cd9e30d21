"""The phase timer behind `fly --verbose` and `phases_s`: nested phases count their own time only."""

from __future__ import annotations

from swarm_sim.core.phases import ORDER, Phases, phase_lines


def test_nested_phases_count_their_own_time_and_add_up_to_the_wall():
    now = [0.0]
    phases = Phases(clock=lambda: now[0])

    def advance(seconds: float) -> None:
        now[0] += seconds

    with phases("flight"):
        advance(1.0)
        phases.call("compile", advance, 3.0)  # a compilation inside the flight's phase is not the flight's
        advance(2.0)
    with phases("flight"):  # entered again: accumulated
        advance(0.5)
    phases.call("scenario", advance, 0.25)
    assert phases.seconds == {"flight": 3.5, "compile": 3.0, "scenario": 0.25}
    assert sum(phases.seconds.values()) == now[0]
    assert list(phases.rounded()) == [n for n in ORDER if n in phases.seconds]  # reported in the order fly runs them


def test_a_phase_left_by_an_exception_is_still_charged():
    now = [0.0]
    phases = Phases(clock=lambda: now[0])
    try:
        with phases("plan"):
            now[0] += 2.0
            raise ValueError
    except ValueError:
        pass
    assert phases.seconds == {"plan": 2.0}
    assert phase_lines({"plan": 2.0, "flight": 6.0})[1].split()[:2] == ["flight:", "6.00"]


def test_notes_go_to_the_log_as_they_happen_and_nowhere_without_one():
    lines: list[str] = []
    phases = Phases(log=lines.append)
    phases.note("segment 0-300")
    assert lines == ["segment 0-300"]
    Phases().note("dropped")  # no log: nothing to hand it to, and no error


def test_a_segment_line_names_its_steps_time_and_the_loads_over_capacity():
    from swarm_sim.apps.fly import segment_line

    load, capacity = {"cell": 50, "loners": 3}, {"cell": 48, "loners": 16}
    line = segment_line(300, 600, 1000, seconds=4.5, compiled=1.5, load=load, capacity=capacity)
    assert line.startswith("segment 300-600 of 1,000 steps: 3.00 s (10.00 ms a step), compile 1.50 s;")
    assert "cell 50/48!" in line and "loners 3/16" in line and "16!" not in line
