"""The Qwen2.5-VL example's adapter logic with fake processor/model objects (no transformers,
no weights): request → chat template input and images, generate → decoded answer; and its
stdlib OpenAI-compatible client against a fake urlopen. One real ModelRequest comes from an
episode with a recording callable."""

from __future__ import annotations

import io
import json
import sys
from typing import Any, Dict, List

import numpy as np
import pytest

import panonav


def test_the_example_imports_without_transformers():
    import qwen_vl_transformers as ex

    assert "transformers" not in sys.modules
    assert callable(ex.load_qwen_vl) and callable(ex.main)


@pytest.fixture(scope="module")
def requests() -> Dict[str, panonav.ModelRequest]:
    """Real requests of each kind, recorded from a short episode."""
    seen: Dict[str, panonav.ModelRequest] = {}

    def mllm(req):
        seen.setdefault(req.purpose.split(":")[0], req)
        if req.purpose.startswith("local"):
            return {"objects": [], "room_type": "hallway", "target_likelihood": 0.1,
                    "information_richness": 0.5, "explorable": True}
        return {"objects": ["door"], "room_type": "hallway", "description": "a hallway"}

    def llm(req):
        seen.setdefault(req.purpose, req)
        return '{"direction": 2, "found": false, "reason": "open"}'

    panonav.run_episode(mllm=mllm, llm=llm, max_steps=3, rig_360=True)
    assert {"local", "global", "decision"} <= set(seen)
    return seen


class FakeBatch(dict):
    """What a processor returns: a dict of tensors with .to(device)."""

    def to(self, device):
        self["device"] = device
        return self


class FakeProcessor:
    def __init__(self):
        self.templates: List[Any] = []
        self.calls: List[Dict[str, Any]] = []

    def apply_chat_template(self, conversation, tokenize, add_generation_prompt):
        assert tokenize is False and add_generation_prompt is True
        self.templates.append(conversation)
        return "<prompt with %d images>" % sum(
            p["type"] == "image" for m in conversation for p in m["content"])

    def __call__(self, text, images, padding, return_tensors):
        self.calls.append(dict(text=text, images=images))
        return FakeBatch(input_ids=[[1, 2, 3]], pixel_values="pixels")

    def batch_decode(self, ids, skip_special_tokens, clean_up_tokenization_spaces):
        assert skip_special_tokens
        return [" ".join("tok%d" % i for i in row) for row in ids]


class FakeModel:
    device = "cuda:0"

    def __init__(self):
        self.kwargs: List[Dict[str, Any]] = []

    def generate(self, **kwargs):
        self.kwargs.append(kwargs)
        # prompt tokens then the answer's
        return [list(kwargs["input_ids"][0]) + [7, 8]]


def test_request_to_chat_keeps_text_and_images_in_order(requests):
    import qwen_vl_transformers as ex

    local = requests["local"]
    conv, images = ex.request_to_chat(local)
    assert [m["role"] for m in conv] == ["system", "user"]
    parts = conv[1]["content"]
    assert [p["type"] for p in parts] == ["text", "image", "image"]
    assert "sofa" in parts[0]["text"]
    assert len(images) == 2 and all(i.shape == (480, 640, 3) and i.dtype == np.uint8 for i in images)
    assert np.array_equal(images[0], local.arrays()[0])
    g_conv, g_images = ex.request_to_chat(requests["global"])
    assert len(g_images) == 6
    d_conv, d_images = ex.request_to_chat(requests["decision"])
    assert d_images == [] and all(p["type"] == "text" for m in d_conv for p in m["content"])


def test_qwen_backend_generates_and_decodes_the_answer_only(requests):
    import qwen_vl_transformers as ex

    proc, model = FakeProcessor(), FakeModel()
    backend = ex.QwenVLBackend(model, proc, max_new_tokens=64)
    answer = backend(requests["local"])
    assert answer == "tok7 tok8", "the prompt's tokens are cut off"
    assert proc.calls[0]["text"] == ["<prompt with 2 images>"]
    assert len(proc.calls[0]["images"]) == 2
    kw = model.kwargs[0]
    assert kw["max_new_tokens"] == 64 and kw["do_sample"] is False
    assert kw["device"] == "cuda:0" and kw["pixel_values"] == "pixels"
    # a text-only request passes no images to the processor
    backend(requests["decision"])
    assert proc.calls[1]["images"] is None


class FakeResponse(io.BytesIO):
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


def test_openai_compatible_llm_sends_the_schema_and_reads_the_content(requests):
    import qwen_vl_transformers as ex

    sent = []

    def urlopen(req, timeout):
        sent.append((req, timeout))
        reply = {"choices": [{"message": {"content": '{"direction": 3, "found": false}'}}]}
        return FakeResponse(json.dumps(reply).encode())

    llm = ex.OpenAICompatibleLLM("http://127.0.0.1:9/v1/", "deepseek-chat", api_key="k",
                                 timeout_s=5, urlopen=urlopen)
    assert llm(requests["decision"]) == '{"direction": 3, "found": false}'
    req, timeout = sent[0]
    assert req.full_url == "http://127.0.0.1:9/v1/chat/completions" and timeout == 5
    assert req.get_header("Authorization") == "Bearer k"
    body = json.loads(req.data)
    assert body["model"] == "deepseek-chat"
    assert body["response_format"]["json_schema"]["name"] == "decision"
    assert body["messages"][0]["role"] == "system"
    # images go as data URLs
    b = llm.body(requests["local"])
    urls = [p["image_url"]["url"] for m in b["messages"] for p in m["content"]
            if p["type"] == "image_url"]
    assert len(urls) == 2 and all(u.startswith("data:image/png;base64,iVBOR") for u in urls)

    def bad(req, timeout):
        return FakeResponse(b'{"error": "overloaded"}')

    with pytest.raises(RuntimeError, match="unexpected reply"):
        ex.OpenAICompatibleLLM("http://x/v1", "m", urlopen=bad)(requests["decision"])
