from pointing.run.paper_check import error_recovery, neurons_after_episodes, summary


def _metrics():
    neurons = [min(1 + i // 20, 18) for i in range(600)] + [18 + min(i // 30, 7) for i in range(400)]
    erms = [0.5 / (1 + i / 10) for i in range(600)] + [0.2 if i < 20 else 0.01 for i in range(400)]
    stages = [
        {"name": "a_babbling", "start_iteration": 0, "end_iteration": 580, "stimuli": 200},
        {"name": "b_reach_in_range", "start_iteration": 580, "end_iteration": 600, "stimuli": 16},
        {"name": "c_attempt", "start_iteration": 600, "end_iteration": 600, "stimuli": 16},
        {"name": "e_interaction", "start_iteration": 600, "end_iteration": 600, "stimuli": 1},
    ]
    for episode in range(12):
        at = 600 + 30 * (episode + 1)
        stages.append({"name": "c_attempt", "start_iteration": at, "end_iteration": at, "stimuli": 1})
    return {"mran": {"neurons": neurons, "erms": erms, "neurons_at_reaching_end": 18, "neurons_final": 25},
            "stages": stages}


def test_paper_numbers_from_crafted_metrics():
    m = _metrics()
    s = summary(m)
    assert s["neurons_at_reaching_end"] == 18 and s["stage_b_stimuli"] == 16
    assert s["share_of_reaching_neurons_by_250"] == round(13 / 18, 3)
    assert s["error_250_over_first_50"] < 0.2
    # the 11th (c) opens at 600 + 30 * 10: 299 iterations into pointing, 18 + 9 capped at 7 added
    assert neurons_after_episodes(m, 10) == 18 + min(299 // 30, 7)
    recovery = error_recovery(m)
    assert recovery["peak"] == 0.2 and recovery["recovered_after"] == 20
    assert recovery["before"] < 0.01


def test_missing_stages_give_none_not_errors():
    m = _metrics()
    m["stages"] = m["stages"][:2]
    assert error_recovery(m)["recovered_after"] is None
    assert neurons_after_episodes(m, 10) is None
