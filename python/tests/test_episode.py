"""run_episode: the offline default, Python callables as the MLLM and the LLM (scripted from
the ground-truth episode's log, reaching the sofa in the very same episode), an OpenAI-compatible
endpoint given as a dict, exceptions raised by callables (propagated, log closed and readable),
and bad input as clear Python exceptions."""

from __future__ import annotations

import collections
import hashlib
import http.server
import json
import logging
import threading
from typing import Any, Dict, List

import numpy as np
import pytest

import panonav
from conftest import EPISODE, compressed_images, read_log


def sha(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


@pytest.fixture(scope="module")
def truth(tmp_path_factory) -> Dict[str, Any]:
    """The offline (ground-truth) episode with its log, and what a perfect model would answer:
    each view's local description keyed by the view's PNG bytes, each panorama's global summary
    keyed by its six views, the decisions and the approach's local descriptions in order."""
    path = tmp_path_factory.mktemp("truth") / "truth.mcap"
    report = panonav.run_episode(log=path, **EPISODE)
    assert report["metrics"]["success"], report
    log = read_log(path)
    images = compressed_images(path)
    parses = log.messages["/panonav/parse"]
    assert len(parses) == report["decisions"]
    locals_by_image: Dict[str, Any] = {}
    globals_by_views: Dict[tuple, Any] = {}
    for i, p in enumerate(parses):
        keys = []
        for local in p["locals"]:
            d = local["direction"]
            key = sha(images["/camera/%d/image" % d][i])
            locals_by_image[key] = local
            keys.append(key)
        globals_by_views[tuple(keys)] = p["global"]
    return dict(
        report=report,
        locals=locals_by_image,
        globals=globals_by_views,
        decisions=[
            {k: d[k] for k in ("direction", "found", "reason")}
            for d in log.messages["/panonav/decision"]
        ],
        approach=[a["local"] for a in log.messages["/panonav/approach"]],
    )


def fenced(prose: str, value: Any) -> str:
    return "%s\n\n```json\n%s\n```\n" % (prose, json.dumps(value, indent=2))


class ScriptedMLLM:
    """A multimodal model that answers what the ground truth says for the views it is shown,
    in the forms models write (fenced JSON with prose, bare JSON, a dict), and records the
    request shapes. It is called from several threads at once.

    A step's local request for direction 1 and its global request show the same first view; an
    approach step (the forward view alone, while closing in on the target) asks for its local
    description only: a view the ground truth's panoramas never showed is an approach step, and
    a panorama's view is paired with its step's global request (sent beside it), which an
    approach step's never is."""

    name = "scripted-mllm"

    def __init__(self, truth: Dict[str, Any]) -> None:
        self.truth = truth
        self.lock = threading.Condition()
        self.globals_seen: Dict[str, collections.deque] = collections.defaultdict(
            collections.deque
        )
        self.approach_i = 0
        self.calls = collections.Counter()
        self.problems: List[str] = []
        self.first_views: List[np.ndarray] = []

    def __call__(self, req: panonav.ModelRequest) -> Any:
        with self.lock:
            self.calls[req.purpose.split(":")[0]] += 1
        if req.schema is None:
            self.problems.append("no schema for %s" % req.purpose)
        if req.purpose.startswith("local:"):
            return self.local(req)
        if req.purpose == "global":
            return self.global_summary(req)
        self.problems.append("unexpected request %r" % req.purpose)
        raise AssertionError("unexpected request %r" % req.purpose)

    def local(self, req: panonav.ModelRequest) -> Any:
        if req.num_images != 2 or req.schema_name != "local_description":
            self.problems.append("local request %r" % req)
        arrays = req.arrays()
        if any(a.shape != (480, 640, 3) or a.dtype != np.uint8 for a in arrays):
            self.problems.append("local images %s" % [(a.shape, a.dtype) for a in arrays])
        key = sha(req.images[0])
        approach = False
        if req.purpose == "local:1" and key not in self.truth["locals"]:
            approach = True
        elif req.purpose == "local:1":
            # a panorama's view comes with its step's global request; an approach step's view
            # that a panorama also showed (a look after a blocked step) comes alone
            with self.lock:
                paired = self.lock.wait_for(lambda: self.globals_seen[key], timeout=10)
                approach = not paired
                if paired:
                    self.globals_seen[key].popleft()
                if not approach and len(self.first_views) < 1:
                    self.first_views.append(arrays[0])
        if approach:
            with self.lock:
                i = self.approach_i
                self.approach_i += 1
            if i >= len(self.truth["approach"]):
                self.problems.append("approach step %d beyond the recorded run" % i)
                raise AssertionError("approach beyond the recorded run")
            return json.dumps(self.truth["approach"][i])
        local = self.truth["locals"].get(key)
        if local is None:
            self.problems.append("a view the ground truth never saw (%s)" % req.purpose)
            raise AssertionError("unknown view")
        # some answers fenced with prose around, some a dict (sent as JSON)
        return fenced("Here is what I see in this direction:", local) if int(key[:2], 16) % 2 else local

    def global_summary(self, req: panonav.ModelRequest) -> Any:
        keys = [sha(b) for b in req.images]
        with self.lock:
            self.globals_seen[keys[0]].append(len(keys))
            self.lock.notify_all()
        if len(keys) == 1:  # an approach step: only the local description is used
            return {"objects": [], "room_type": "unknown", "description": "the view ahead"}
        g = self.truth["globals"].get(tuple(keys))
        if g is None:
            self.problems.append("a panorama the ground truth never saw")
            raise AssertionError("unknown panorama")
        return fenced("Summary of the panorama:", g)


class ScriptedLLM:
    """A decision model that answers the ground truth's decisions in order (an object with a
    ``chat`` method rather than a function)."""

    def __init__(self, decisions: List[Dict[str, Any]]) -> None:
        self.decisions = decisions
        self.prompts: List[str] = []

    def chat(self, req: panonav.ModelRequest) -> str:
        assert req.purpose == "decision" and req.num_images == 0, req
        i = len(self.prompts)
        self.prompts.append(req.prompt)
        return json.dumps(self.decisions[i])


def test_offline_default_matches_its_own_rerun(truth):
    r = truth["report"]
    assert r["parser"] == "ground-truth" and r["decider"].startswith("heuristic")
    assert r["model_calls"] == 0
    again = panonav.run_episode(**EPISODE)
    assert again["metrics"] == r["metrics"]
    assert again["trajectory"] == r["trajectory"]


def test_python_callables_reach_the_sofa_in_the_ground_truth_episode(truth, tmp_path):
    mllm = ScriptedMLLM(truth)
    llm = ScriptedLLM(truth["decisions"])
    lines: List[str] = []
    log = tmp_path / "callables.mcap"
    r = panonav.run_episode(mllm=mllm, llm=llm, log=log, progress=lines.append, **EPISODE)
    assert mllm.problems == []
    m = r["metrics"]
    assert m["success"] and m["called_stop"], r
    # the same episode, to the step: the callables got the right views and their answers
    # were read as the ground truth's
    assert m == truth["report"]["metrics"]
    assert r["trajectory"] == truth["report"]["trajectory"]
    assert r["fallbacks"] == 0
    assert r["parser"] == "mllm:python:scripted-mllm"
    assert r["decider"] == "llm:python:ScriptedLLM"
    assert len(llm.prompts) == r["decisions"] == truth["report"]["decisions"]
    assert "sofa" in llm.prompts[0]
    assert mllm.calls["local"] >= 6 * r["decisions"] and mllm.calls["global"] >= r["decisions"]
    assert mllm.approach_i == len(truth["approach"]) > 0, "the episode approached the sofa"
    assert r["model_calls"] == sum(mllm.calls.values()) + len(llm.prompts)
    assert any("decision" in line for line in lines)
    # the first view the MLLM saw is what the simulator renders at the start, in RGB order
    sim = panonav.Simulator(target="sofa", seed=EPISODE["seed"], min_distance=3.0)
    assert np.allclose(sim.pose["position"], r["start"]["position"])
    assert np.array_equal(sim.panorama(views=6)[0], mllm.first_views[0])
    # the log keeps the Python models' raw answers
    calls = read_log(log).messages["/panonav/model_call"]
    assert len(calls) == r["model_calls"]
    assert any(c["raw_answer"].startswith("Here is what I see") for c in calls)


def test_a_raising_callable_propagates_and_leaves_a_readable_log(tmp_path):
    class Boom(Exception):
        pass

    calls = collections.Counter()

    def mllm(req):
        calls[req.purpose] += 1
        if req.purpose == "global":
            raise Boom("the model fell over on %s" % req.purpose)
        return {"objects": [], "room_type": "hallway", "target_likelihood": 0.1,
                "information_richness": 0.5, "explorable": True}

    log = tmp_path / "boom.mcap"
    with pytest.raises(Boom, match="fell over on global"):
        panonav.run_episode(mllm=mllm, log=log, max_steps=300, rig_360=True)
    assert calls["global"] == 1, "no model call after the exception"
    lg = read_log(log)
    assert lg.finished and lg.summary is not None
    assert lg.metadata["result"]["interrupted"] == "true"
    assert lg.metadata["episode"]["parser"].endswith(".<locals>.mllm")
    errors = [c["error"] for c in lg.messages["/panonav/model_call"] if c.get("error")]
    assert any("fell over" in e for e in errors), errors
    (result,) = lg.messages["/panonav/result"]
    assert result["interrupted"] is True


def test_an_exception_in_the_decision_callable_and_in_progress_propagate():
    def llm(req):
        raise KeyError("no decision today")

    with pytest.raises(KeyError, match="no decision today"):
        panonav.run_episode(llm=llm, max_steps=100, rig_360=True)

    def progress(line):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        panonav.run_episode(progress=progress, max_steps=100, rig_360=True)


def test_a_callable_returning_a_non_string_is_a_type_error():
    with pytest.raises(TypeError, match="must return a str"):
        panonav.run_episode(llm=lambda req: 42, max_steps=50, rig_360=True)


class _Server(http.server.BaseHTTPRequestHandler):
    bodies: List[Dict[str, Any]] = []

    def do_POST(self):  # noqa: N802 - http.server's name
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        type(self).bodies.append(dict(path=self.path, body=body))
        answer = json.dumps({"direction": 1, "found": False, "reason": "ahead is open"})
        reply = json.dumps({
            "choices": [{"message": {"role": "assistant", "content": answer}}],
            "usage": {"prompt_tokens": 7, "completion_tokens": 3},
        }).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(reply)))
        self.end_headers()
        self.wfile.write(reply)

    def log_message(self, *args):
        pass


def test_an_openai_compatible_endpoint_given_as_a_dict():
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Server)
    t = threading.Thread(target=server.serve_forever, daemon=True)
    t.start()
    try:
        url = "http://127.0.0.1:%d/v1" % server.server_address[1]
        r = panonav.run_episode(
            llm={"base_url": url, "model": "scripted-llm", "timeout_s": 10},
            max_steps=40, rig_360=True,
        )
    finally:
        server.shutdown()
    assert r["decider"] == "llm:openai:scripted-llm@" + url
    assert r["model_calls"] == r["decisions"] >= 1
    assert r["prompt_tokens"] == 7 * r["model_calls"]
    b = _Server.bodies[0]
    assert b["path"] == "/v1/chat/completions" and b["body"]["model"] == "scripted-llm"


class _BusyOnce(_Server):
    busy = True

    def do_POST(self):  # noqa: N802 - http.server's name
        if type(self).busy:
            type(self).busy = False
            self.rfile.read(int(self.headers["Content-Length"]))
            self.send_response(503)
            self.send_header("retry-after-ms", "10")
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        super().do_POST()


def test_model_retries_are_logged_to_python_logging(caplog):
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _BusyOnce)
    t = threading.Thread(target=server.serve_forever, daemon=True)
    t.start()
    try:
        url = "http://127.0.0.1:%d/v1" % server.server_address[1]
        with caplog.at_level(logging.INFO):
            r = panonav.run_episode(llm={"base_url": url, "model": "busy-llm", "timeout_s": 10},
                                    max_steps=12, rig_360=True)
    finally:
        server.shutdown()
    assert r["model_calls"] >= 1
    retries = [rec for rec in caplog.records if "retrying" in rec.getMessage()]
    assert retries and retries[0].name.startswith("panonav_agent"), caplog.records
    assert retries[0].levelno == logging.INFO


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(target="unicorn"), ValueError, "unknown target 'unicorn'.*sofa"),
        (dict(views=4), ValueError, "views = 4"),
        (dict(colour="red"), ValueError, "unknown field `colour`"),
        (dict(memory_policy="sometimes"), ValueError, "memory_policy|sometimes"),
        (dict(start=(100.0, 100.0)), ValueError, "not on a navigable floor"),
        (dict(start="1,2"), TypeError, "tuple"),
        (dict(start=(1.0,)), ValueError, "2 .* or 3"),
        (dict(one_step=True), ValueError, "one-step decisions need a multimodal model"),
        (dict(mllm=42), TypeError, "mllm must be None"),
        (dict(llm={"model": "x"}), ValueError, "base_url"),
        (dict(scene="/nonexistent/house.glb"), FileNotFoundError, "cannot read scene file"),
        (dict(prompts="/nonexistent/prompts"), ValueError, "bad configuration"),
        (dict(log="/nonexistent/folder/ep.mcap"), OSError, "cannot create the episode log"),
        (dict(goal_steps=0), ValueError, "goal_steps = 0"),
        (dict(stop_distance=-1.0), ValueError, "stop_distance = -1"),
        (dict(max_goal=0.1), ValueError, "max_goal = 0.1"),
    ],
)
def test_bad_input_raises_clear_exceptions(kwargs, error, match):
    with pytest.raises(error, match=match):
        panonav.run_episode(max_steps=5, **kwargs)


def test_a_broken_scene_file_is_a_scene_error(tmp_path):
    bad = tmp_path / "broken.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(panonav.SceneError, match="broken.glb") as e:
        panonav.run_episode(scene=bad, max_steps=5)
    assert isinstance(e.value, RuntimeError)
    with pytest.raises(panonav.SceneError):
        panonav.Simulator(scene=bad)


def test_the_controller_options_reach_the_controller():
    # a one-motion budget per goal: every decision ends after at most one motion, so the
    # decisions take the steps (12 capture turns + 1 motion each; the budget may end during
    # the next panorama's turns)
    r = panonav.run_episode(target="sofa", seed=1, goal_steps=1, approach_steps=1, max_steps=60)
    assert r["decisions"] >= 4
    assert r["metrics"]["steps"] <= 13 * r["decisions"] + 12
    assert not r["metrics"]["success"]
