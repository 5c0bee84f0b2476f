"""Evaluate an episode set on a Ray cluster: one Ray task per shard, results merged.

Each Ray task runs ``panonav.evaluate`` on shard ``i/N`` of the set (jobs ``j`` with ``j % N == i``)
into its own results folder and returns its records; the driver writes the merged
``results.jsonl`` and prints the summary table. The scenes (and the episode file) must be
readable at the same path on every node (a shared file system), as with Habitat datasets.

    pip install ./python ray
    panonav episodes gen --houses 5 --episodes-per-house 10 -o bench
    python python/examples/ray_eval.py bench/episodes.json --shards 4 --out ray-results
    python python/examples/ray_eval.py bench/episodes.json --address auto   # a running cluster

Model backends: pass ``--llm-url``/``--mllm-url`` (OpenAI-compatible endpoints reachable from
every node); without them each task runs the offline default (ground-truth parser + heuristic
planner). Any other ``panonav run`` option goes through ``--option key=value``.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any, Dict, List, Optional


def evaluate_on_ray(
    episodes: str,
    out_root: str,
    shards: int,
    options: Optional[Dict[str, Any]] = None,
    workers_per_task: int = 1,
    address: Optional[str] = None,
) -> Dict[str, Any]:
    """Runs the set as ``shards`` Ray tasks, merges their records into
    ``out_root/results.jsonl`` and returns the summary (``panonav.summarize``)."""
    import ray

    import panonav

    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False)

    # defined here so that Ray ships the function itself to the workers (cloudpickle pickles
    # nested functions by value), whose Python path need not hold this script
    def shard_task(episodes, out_root, index, count, options, workers):
        import os

        import panonav

        out = os.path.join(out_root, f"shard-{index}")
        panonav.evaluate(episodes, out, shard=(index, count), workers=workers, **options)
        return panonav.read_results(out)

    task = ray.remote(num_cpus=workers_per_task)(shard_task)
    futures = [
        task.remote(
            os.path.abspath(episodes),
            os.path.abspath(out_root),
            i,
            shards,
            options or {},
            workers_per_task,
        )
        for i in range(shards)
    ]
    records: List[Dict[str, Any]] = [r for part in ray.get(futures) for r in part]
    os.makedirs(out_root, exist_ok=True)
    merged = os.path.join(out_root, "results.jsonl")
    with open(merged, "w", encoding="utf-8") as f:
        for r in records:
            f.write(json.dumps(r) + "\n")
    # read back through the wheel: the same dedup (last record of a run wins) as `eval merge`
    return panonav.summarize(panonav.merge_results([merged]))


def _options(args: argparse.Namespace) -> Dict[str, Any]:
    opts: Dict[str, Any] = {}
    if args.llm_url:
        opts["llm"] = {"base_url": args.llm_url, "model": args.llm_model or "default"}
    if args.mllm_url:
        opts["mllm"] = {"base_url": args.mllm_url, "model": args.mllm_model or "default"}
    for kv in args.option:
        k, _, v = kv.partition("=")
        try:
            opts[k] = json.loads(v)
        except json.JSONDecodeError:
            opts[k] = v
    return opts


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("episodes")
    p.add_argument("--out", default="ray-results")
    p.add_argument("--shards", type=int, default=2)
    p.add_argument("--workers-per-task", type=int, default=1)
    p.add_argument("--address", default=None, help="Ray cluster address (default: start one)")
    p.add_argument("--llm-url")
    p.add_argument("--llm-model")
    p.add_argument("--mllm-url")
    p.add_argument("--mllm-model")
    p.add_argument("--option", action="append", default=[], help="key=value (JSON value)")
    args = p.parse_args()
    summary = evaluate_on_ray(
        args.episodes,
        args.out,
        args.shards,
        _options(args),
        args.workers_per_task,
        args.address,
    )
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
