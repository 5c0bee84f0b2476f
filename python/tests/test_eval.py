"""panonav.evaluate / merge_results / read_results / summarize / generate_episodes on a small
generated episode set: records as dicts, shards that merge into the whole run, resume, and
Python callables as backends from worker threads."""

from __future__ import annotations

import json
import threading

import pytest

import panonav


@pytest.fixture(scope="module")
def episode_set(tmp_path_factory):
    d = tmp_path_factory.mktemp("set")
    path = panonav.generate_episodes(d, seed=0, houses=1, episodes_per_house=2, min_distance=2.0)
    return path


def test_generated_set_is_a_native_episode_file(episode_set):
    data = json.loads(open(episode_set).read())
    assert len(data["episodes"]) == 2
    assert all(e["object_category"] for e in data["episodes"])


def test_evaluate_shards_merge_and_resume(episode_set, tmp_path):
    seen = []
    whole = panonav.evaluate(episode_set, tmp_path / "whole", max_steps=80, rig_360=True,
                             workers=2, progress=seen.append)
    assert len(whole) == 2 and len(seen) == 2
    assert seen[-1]["done"] == 2 and seen[-1]["total"] == 2
    for r in whole:
        assert r["variant"] == "default" and r["parser"] == "ground-truth"
        assert r["error"] is None and r["steps"] <= 120
    # two shards run the same jobs; merged, they are the whole run
    a = panonav.evaluate(episode_set, tmp_path / "s0", shard="0/2", max_steps=80, rig_360=True)
    b = panonav.evaluate(episode_set, tmp_path / "s1", shard=(1, 2), max_steps=80, rig_360=True)
    assert len(a) + len(b) == 2
    merged = panonav.merge_results([tmp_path / "s0", tmp_path / "s1" / "results.jsonl"])
    key = lambda r: (r["episode_id"], r["repeat"])  # noqa: E731
    strip = lambda r: {k: v for k, v in r.items() if k not in ("wall_seconds", "model_seconds")}  # noqa: E731
    assert sorted(map(strip, merged), key=key) == sorted(map(strip, whole), key=key)
    # resume: nothing left to run
    assert panonav.evaluate(episode_set, tmp_path / "whole", max_steps=80, rig_360=True) == []
    assert len(panonav.read_results(tmp_path / "whole")) == 2
    s = panonav.summarize(merged)
    assert s["overall"]["episodes"] == 2 and s["grouped_by"] == "category"
    sr = sum(r["success"] for r in whole) / 2
    assert s["overall"]["success_rate"] == pytest.approx(sr)
    assert panonav.summarize(merged, by="variant")["rows"][0]["label"] == "default"


def test_evaluate_runs_ablations_and_the_deadlock_test(episode_set, tmp_path):
    seen = []
    # the full method and 3 views; one-step needs a multimodal model: skipped, with a warning
    with pytest.warns(UserWarning, match="skipping 'one-step decision'"):
        recs = panonav.evaluate(episode_set, tmp_path / "abl", ablation="views,decoupling",
                                max_steps=15, rig_360=True, progress=seen.append)
    assert sorted({r["variant"] for r in recs}) == ["3 views (forward)", "PanoNav (full)"]
    assert len(recs) == 4 and {p["variant"] for p in seen} == {r["variant"] for r in recs}
    dl = panonav.evaluate(episode_set, tmp_path / "dl", deadlock_test=True, repeats=2,
                          max_steps=15, rig_360=True)
    assert sorted({r["variant"] for r in dl}) == ["PanoNav (full)", "w/o memory"]
    assert len(dl) == 2 * 2 * 2 and {r["repeat"] for r in dl} == {0, 1}
    with pytest.raises(ValueError, match="unknown ablation 'colour'"):
        panonav.evaluate(episode_set, tmp_path / "bad", ablation=["colour"])


def test_evaluate_with_a_python_decision_callable_on_workers(episode_set, tmp_path):
    threads = set()

    def llm(req):
        threads.add(threading.get_ident())
        return {"direction": 1, "found": False, "reason": "straight on"}

    recs = panonav.evaluate(episode_set, tmp_path, llm=llm, workers=2, variant="ahead",
                            max_steps=40, rig_360=True)
    assert len(recs) == 2
    assert all(r["decider"] == "llm:python:test_evaluate_with_a_python_decision_callable_on_workers.<locals>.llm"
               and r["model_calls"] >= 1 and r["variant"] == "ahead" for r in recs)


def test_evaluate_errors(episode_set, tmp_path):
    with pytest.raises(ValueError, match="shard"):
        panonav.evaluate(episode_set, tmp_path, shard="3/2")
    with pytest.raises(ValueError, match="workers = 0: the worker threads must be an integer from 1"):
        panonav.evaluate(episode_set, tmp_path, workers=0)
    with pytest.raises(ValueError, match="cell = NaN"):
        panonav.evaluate(episode_set, tmp_path, cell=float("nan"))
    with pytest.raises(ValueError, match="memory = 4294967296"):
        panonav.evaluate(episode_set, tmp_path, memory=4294967296)
    with pytest.raises(ValueError, match="unknown field"):
        panonav.evaluate(episode_set, tmp_path, colour="red")
    with pytest.raises(OSError, match="cannot read episode set"):
        panonav.evaluate(tmp_path / "missing.json", tmp_path)
    with pytest.raises(ValueError, match="by ="):
        panonav.summarize([], by="colour")

    def boom(req):
        raise RuntimeError("decision backend down")

    with pytest.raises(RuntimeError, match="decision backend down"):
        panonav.evaluate(episode_set, tmp_path / "boom", llm=boom, max_steps=40, rig_360=True)


def test_evaluate_refuses_a_folder_another_evaluation_holds(episode_set, tmp_path):
    import fcntl

    out = tmp_path / "held"
    out.mkdir()
    # what another `panonav eval` / evaluate holds: an OS lock on out/.lock (flock)
    with open(out / ".lock", "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(BlockingIOError, match="in use by another evaluation"):
            panonav.evaluate(episode_set, out, max_steps=40, rig_360=True)
        assert not (out / "results.jsonl").exists()
    # released: the folder is free again
    assert len(panonav.evaluate(episode_set, out, max_steps=40, rig_360=True)) == 2
