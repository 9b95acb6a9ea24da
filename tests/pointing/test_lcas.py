import pytest

from pointing.learner.lcas import REST_ON_SATURATION, Event, Stage, next_stage


def test_the_paper_sequence_a_to_f():
    stage = Stage.A_BABBLING
    seen = [stage]
    for event in (Event.SATURATED, Event.SATURATED, Event.SATURATED, Event.INTERACTION, Event.CAPTURED):
        stage = next_stage(stage, event)
        seen.append(stage)
    assert seen == [Stage.A_BABBLING, Stage.B_REACH, Stage.C_ATTEMPT, Stage.D_RANDOM,
                    Stage.E_INTERACTION, Stage.C_ATTEMPT]


def test_pointing_may_be_recognised_before_the_temperature_is_raised():
    assert next_stage(Stage.C_ATTEMPT, Event.INTERACTION) is Stage.E_INTERACTION


def test_impossible_transitions_are_refused():
    with pytest.raises(ValueError, match="no transition from a_babbling on interaction"):
        next_stage(Stage.A_BABBLING, Event.INTERACTION)
    with pytest.raises(ValueError):
        next_stage(Stage.E_INTERACTION, Event.SATURATED)


def test_only_reaching_stages_rest_on_saturation():
    assert {Stage.A_BABBLING, Stage.B_REACH} == REST_ON_SATURATION
    assert [s.value for s in Stage] == ["a_babbling", "b_reach_in_range", "c_attempt", "d_random", "e_interaction"]
