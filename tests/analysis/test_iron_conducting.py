"""``analysis.beyond.iron_conducting``: its trials cover every box, model and seed, and its summary
states each pair's closed loops over the seeds (hand-made records: the mean and range of the mean
errors, how many runs completed or hit the wall and when)."""

from analysis.beyond import iron_conducting


def _record(name, model, seed, error_mm, end=None):
    return {
        "object": name,
        "model": model,
        "seed": seed,
        "mean_position_error_m": error_mm * 1e-3,
        "completed": end is None,
        "end_time_s": 900.0 if end is None else end,
    }


def test_the_trials_cover_every_box_model_and_seed():
    jobs = iron_conducting.jobs(60.0)
    keys = {(j["object"], j["model"], j["seed"]) for j in jobs}
    assert len(keys) == len(jobs)
    seeds = iron_conducting.SEEDS
    for name in iron_conducting.BOXES:
        for model in iron_conducting.MODELS:
            assert {(name, model, s) for s in seeds} <= keys
    for name in iron_conducting.CONDUCTING:
        assert {(name, "fig14_adaptive", s) for s in seeds} <= keys
    assert all(j["overrides"]["simulation"]["duration_s"] <= 2400.0 for j in jobs)


def test_the_summary_gives_each_pair_over_the_seeds():
    plain, conducting = iron_conducting.PLAIN[0], iron_conducting.CONDUCTING[0]
    results = [
        _record(plain, "sphere", 0, 20.0, end=60.0),
        _record(plain, "sphere", 1, 30.0, end=90.0),
        _record(conducting, "sphere", 0, 10.0, end=120.0),
        _record(conducting, "sphere", 1, 14.0),
        _record(plain, "response", 0, 1.0),
        _record(plain, "response", 1, 2.0),
        _record(conducting, "response", 0, 1.5),
        _record(conducting, "response", 1, 2.5),
    ]
    text = iron_conducting.summary_text(results, None)
    label = plain.split("_")[-1]
    assert text.startswith(f"{label} iron; sphere: 25.0 mm (20.0-30.0), wall 2/2 at 60-90 s -> ")
    assert "12.0 mm (10.0-14.0), wall 1/2 at 120 s conducting" in text
    assert "response: 1.5 mm (1.0-2.0), 2/2 completed -> 2.0 mm (1.5-2.5), 2/2 completed" in text
    assert text.endswith("(mean over seeds 0, 1)")
    # One seed: no range, no counts.
    single = iron_conducting.summary_text([r for r in results if r["seed"] == 0], None)
    assert "sphere: 20.0 mm, wall at 60 s -> 10.0 mm, wall at 120 s conducting" in single
