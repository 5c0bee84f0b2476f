"""MemoryQueue of Python objects, the ModelRequest helpers, and the documented public API
(``help(panonav)`` shows every function and class with its docstring)."""

from __future__ import annotations

import gc
import inspect
import subprocess
import sys
import weakref

import pytest

import panonav


def test_memory_queue_is_a_bounded_fifo_of_python_objects():
    q = panonav.MemoryQueue(3)
    assert len(q) == 0 and not q.is_full and q.capacity == 3
    assert q.newest is None and q.oldest is None
    entries = [{"room": "kitchen"}, ("pose", 1.0, 2.0), "hallway"]
    for e in entries:
        assert q.push(e) is None
    assert q.is_full and len(q) == 3
    assert q.items() == entries and list(q) == entries
    assert q.items()[0] is entries[0], "the objects themselves, not copies"
    dropped = q.push(42)
    assert dropped is entries[0]
    assert q.items() == entries[1:] + [42] and len(q) == 3
    assert q.oldest == entries[1] and q.newest == 42
    assert "MemoryQueue(capacity=3" in repr(q)
    q.clear()
    assert len(q) == 0 and q.capacity == 3 and not q.is_full
    with pytest.raises(ValueError, match="capacity of at least 1"):
        panonav.MemoryQueue(0)
    with pytest.raises(OverflowError):
        panonav.MemoryQueue(-1)


def test_memory_queue_entries_are_released_and_cycles_collected():
    class Entry:
        pass

    e = Entry()
    ref = weakref.ref(e)
    q = panonav.MemoryQueue(2)
    q.push(e)
    e.queue = q  # a cycle through the queue
    del e, q
    gc.collect()
    assert ref() is None


def test_public_api_is_documented():
    public = [n for n in panonav.__all__ if not n.startswith("__") and n != "ACTIONS"]
    for name in public:
        obj = getattr(panonav, name)
        assert obj.__doc__ and len(obj.__doc__.strip()) > 20, name
    for cls in (panonav.Simulator, panonav.MemoryQueue, panonav.ModelRequest):
        for attr in dir(cls):
            if attr.startswith("_"):
                continue
            doc = getattr(cls, attr).__doc__
            assert doc and doc.strip(), "%s.%s has no docstring" % (cls.__name__, attr)
    sig = inspect.signature(panonav.run_episode)
    assert list(sig.parameters)[:3] == ["scene", "target", "seed"]
    assert sig.parameters["target"].default == "sofa"
    assert sig.parameters["options"].kind is inspect.Parameter.VAR_KEYWORD
    assert panonav.__version__


def test_help_shows_the_documented_functions():
    out = subprocess.run(
        [sys.executable, "-c", "import panonav; help(panonav)"],
        check=True, capture_output=True, text=True, timeout=120,
        env={"PAGER": "cat", "PATH": "/usr/bin:/bin", "TERM": "dumb"},
    ).stdout
    for needle in [
        "PanoNav: mapless, RGB-only",
        "run_episode(scene=None, target='sofa'",
        "Runs one navigation episode and returns its report as a dict.",
        "class Simulator",
        "geodesic_distance(self, /, point=None)",
        "dot_matrix(image, rows=6, cols=6)",
        "class MemoryQueue",
        "class ModelRequest",
        "evaluate(episodes, out_dir",
        "merge_results(paths)",
        "openai_messages(request",
    ]:
        assert needle in out, needle


class _FakeRequest:
    """What openai_messages reads of a ModelRequest."""

    messages = [
        {"role": "system", "content": [{"type": "text", "text": "You parse views."}]},
        {"role": "user", "content": [{"type": "text", "text": "Direction 1:"},
                                     {"type": "image", "index": 0}]},
    ]
    images = [b"\x89PNG-fake"]


def test_openai_messages_turns_images_into_data_urls():
    msgs = panonav.openai_messages(_FakeRequest())
    assert msgs[0] == {"role": "system", "content": [{"type": "text", "text": "You parse views."}]}
    img = msgs[1]["content"][1]
    assert img["type"] == "image_url"
    assert img["image_url"]["url"] == "data:image/png;base64,iVBORy1mYWtl"


def test_a_model_request_of_your_own():
    import numpy as np

    img = np.zeros((4, 6, 3), dtype=np.uint8)
    img[..., 2] = 255  # blue
    r = panonav.ModelRequest("Which way?", [img, img[:, ::-1]], purpose="local:2",
                             system="You navigate.", schema={"type": "object"},
                             schema_name="local_description")
    assert r.purpose == "local:2" and r.num_images == 2
    assert r.prompt == "You navigate.\n\nWhich way?"
    assert r.messages[1]["content"] == [{"type": "text", "text": "Which way?"},
                                        {"type": "image", "index": 0},
                                        {"type": "image", "index": 1}]
    assert r.schema == {"type": "object"} and r.schema_name == "local_description"
    (a, b) = r.arrays()
    assert a.shape == (4, 6, 3) and (a[..., 2] == 255).all() and (a[..., :2] == 0).all()
    assert r.images[0].startswith(b"\x89PNG\r\n\x1a\n")
    plain = panonav.ModelRequest("hi")
    assert plain.purpose == "decision" and plain.schema is None and plain.images == []
    with pytest.raises(TypeError, match=r"images\[0\] must be a numpy uint8 array"):
        panonav.ModelRequest("x", [np.zeros((2, 2, 3))])


def test_signatures_and_stubs_take_their_defaults_from_the_shared_table():
    import ast
    import pathlib

    defaults = panonav.DEFAULTS
    assert defaults["cell"] == 0.05 and defaults["memory"] == 5 and defaults["views"] == 6
    stub = pathlib.Path(panonav.__file__).with_name("_panonav.pyi")
    tree = ast.parse(stub.read_text())
    stubbed = {f.name: f for f in tree.body if isinstance(f, ast.FunctionDef)}
    checked = 0
    for fn in (panonav.run_episode, panonav.evaluate):
        for name, p in inspect.signature(fn).parameters.items():
            if name in defaults and p.default is not inspect.Parameter.empty:
                assert p.default == defaults[name], (fn.__name__, name, p.default)
                checked += 1
        f = stubbed[fn.__name__]
        args = f.args.args[len(f.args.args) - len(f.args.defaults):] + f.args.kwonlyargs
        values = f.args.defaults + f.args.kw_defaults
        for a, v in zip(args, values):
            if a.arg in defaults and v is not None:
                assert ast.literal_eval(v) == defaults[a.arg], ("stub", fn.__name__, a.arg)
                checked += 1
    assert checked >= 20, checked
