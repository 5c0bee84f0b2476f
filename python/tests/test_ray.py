"""The Ray example on a local Ray instance: shards as Ray tasks, merged, give the same
records as one evaluation in this process."""

from __future__ import annotations

from pathlib import Path

import panonav
import ray_eval  # python/examples, on the path through conftest


def _outcomes(records):
    return sorted(
        (r["episode_id"], r["success"], round(r["spl"], 4), r["steps"]) for r in records
    )


def test_ray_shards_merge_into_the_same_results_as_one_run(tmp_path: Path) -> None:
    import ray

    episodes = panonav.generate_episodes(
        tmp_path / "set", seed=4, houses=1, episodes_per_house=3
    )
    options = {"max_steps": 120}
    direct = panonav.evaluate(episodes, tmp_path / "direct", **options)
    assert len(direct) == 3
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        summary = ray_eval.evaluate_on_ray(episodes, str(tmp_path / "ray"), 2, options)
    finally:
        ray.shutdown()
    merged = panonav.read_results(tmp_path / "ray" / "results.jsonl")
    assert _outcomes(merged) == _outcomes(direct)
    # each shard ran its own part: jobs 0 and 2 in shard 0, job 1 in shard 1
    assert len(panonav.read_results(tmp_path / "ray" / "shard-0")) == 2
    assert len(panonav.read_results(tmp_path / "ray" / "shard-1")) == 1
    assert summary["overall"]["episodes"] == 3
    sr = sum(r["success"] for r in direct) / 3
    assert abs(summary["overall"]["success_rate"] - sr) < 1e-9
