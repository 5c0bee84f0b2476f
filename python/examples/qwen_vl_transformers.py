"""Qwen2.5-VL on Hugging Face ``transformers`` as PanoNav's multimodal parser, an
OpenAI-compatible HTTP endpoint as its decision LLM.

Where the weights are at hand (a GPU with ~20 GB for the 7B model)::

    pip install ./python "transformers>=4.49" torch accelerate
    python python/examples/qwen_vl_transformers.py --model Qwen/Qwen2.5-VL-7B-Instruct \\
        --llm-url http://127.0.0.1:8000/v1 --llm-model Qwen/Qwen2.5-7B-Instruct \\
        --target sofa --seed 2 --log episode.mcap

Without ``--llm-url`` the decision uses the Qwen2.5-VL model too (text-only requests).

The adapter logic is in plain functions and classes that take the processor and model objects
as parameters (``request_to_chat``, ``QwenVLBackend``, ``OpenAICompatibleLLM``), so that it
is unit-tested with fake objects (``python/tests/test_example.py``); ``transformers`` and
``torch`` are imported only inside :func:`load_qwen_vl`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import urllib.request
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import panonav


def request_to_chat(request: "panonav.ModelRequest") -> Tuple[List[Dict[str, Any]], List[Any]]:
    """The request as a Hugging Face chat conversation and its images, in order.

    Text parts stay ``{"type": "text", "text": ...}``; each image part becomes
    ``{"type": "image"}`` (the placeholder Qwen2.5-VL's chat template expands) and its pixels,
    a uint8 array (height, width, 3) in RGB order, go into the image list in the same order.
    """
    arrays = request.arrays()
    conversation: List[Dict[str, Any]] = []
    images: List[Any] = []
    for m in request.messages:
        content: List[Dict[str, Any]] = []
        for part in m["content"]:
            if part["type"] == "image":
                content.append({"type": "image"})
                images.append(arrays[part["index"]])
            else:
                content.append({"type": "text", "text": part["text"]})
        conversation.append({"role": m["role"], "content": content})
    return conversation, images


def _trim_prompt(input_ids: Sequence[Any], generated: Sequence[Any]) -> List[Any]:
    """The generated tokens after each prompt (generate returns prompt + answer)."""
    return [out[len(inp):] for inp, out in zip(input_ids, generated)]


class QwenVLBackend:
    """A PanoNav model backend over a ``transformers`` vision-language model.

    ``processor`` is the model's ``AutoProcessor`` (chat template + image processor), ``model``
    the ``...ForConditionalGeneration`` model. Calls are serialised with a lock: the parser
    sends a step's seven requests from seven threads, and one model generates one at a time.
    """

    name = "qwen2.5-vl-transformers"

    def __init__(
        self,
        model: Any,
        processor: Any,
        max_new_tokens: int = 512,
        lock: Optional[threading.Lock] = None,
    ) -> None:
        self.model = model
        self.processor = processor
        self.max_new_tokens = max_new_tokens
        self.lock = lock or threading.Lock()

    def inputs(self, request: "panonav.ModelRequest") -> Any:
        """The model inputs of a request: chat template text and pixel values, on the device."""
        conversation, images = request_to_chat(request)
        text = self.processor.apply_chat_template(
            conversation, tokenize=False, add_generation_prompt=True
        )
        inputs = self.processor(
            text=[text], images=images or None, padding=True, return_tensors="pt"
        )
        device = getattr(self.model, "device", None)
        if device is not None and hasattr(inputs, "to"):
            inputs = inputs.to(device)
        return inputs

    def __call__(self, request: "panonav.ModelRequest") -> str:
        inputs = self.inputs(request)
        with self.lock:
            generated = self.model.generate(
                **inputs, max_new_tokens=self.max_new_tokens, do_sample=False
            )
        answer = _trim_prompt(inputs["input_ids"], generated)
        return self.processor.batch_decode(
            answer, skip_special_tokens=True, clean_up_tokenization_spaces=False
        )[0]


def load_qwen_vl(
    model_id: str = "Qwen/Qwen2.5-VL-7B-Instruct",
    device_map: str = "auto",
    torch_dtype: str = "auto",
    max_pixels: Optional[int] = 640 * 480,
) -> QwenVLBackend:
    """Loads Qwen2.5-VL with ``transformers`` (imported here, so that this module imports
    without it) and wraps it as a backend."""
    from transformers import AutoProcessor, Qwen2_5_VLForConditionalGeneration

    model = Qwen2_5_VLForConditionalGeneration.from_pretrained(
        model_id, torch_dtype=torch_dtype, device_map=device_map
    )
    kwargs = {"max_pixels": max_pixels} if max_pixels else {}
    processor = AutoProcessor.from_pretrained(model_id, **kwargs)
    return QwenVLBackend(model, processor)


class OpenAICompatibleLLM:
    """A decision LLM on an OpenAI-compatible ``/chat/completions`` endpoint (vLLM, SGLang,
    llama.cpp server, Ollama, hosted APIs), with the standard library only.

    ``urlopen`` is the function that sends the ``urllib.request.Request`` (a parameter so that
    tests can fake the server). The request's JSON Schema is sent as ``response_format``.
    """

    def __init__(
        self,
        base_url: str,
        model: str,
        api_key: Optional[str] = None,
        timeout_s: float = 120.0,
        temperature: float = 0.0,
        max_tokens: int = 1024,
        structured_output: bool = True,
        urlopen: Callable[..., Any] = urllib.request.urlopen,
    ) -> None:
        self.url = base_url.rstrip("/") + "/chat/completions"
        self.model = model
        self.api_key = api_key
        self.timeout_s = timeout_s
        self.temperature = temperature
        self.max_tokens = max_tokens
        self.structured_output = structured_output
        self.urlopen = urlopen
        self.name = "openai-urllib:%s" % model

    def body(self, request: "panonav.ModelRequest") -> Dict[str, Any]:
        """The JSON body for a request."""
        body: Dict[str, Any] = {
            "model": self.model,
            "messages": panonav.openai_messages(request),
            "temperature": self.temperature,
            "max_tokens": self.max_tokens,
        }
        if self.structured_output and request.schema is not None:
            body["response_format"] = {
                "type": "json_schema",
                "json_schema": {"name": request.schema_name or "answer", "schema": request.schema},
            }
        return body

    def __call__(self, request: "panonav.ModelRequest") -> str:
        headers = {"Content-Type": "application/json"}
        if self.api_key:
            headers["Authorization"] = "Bearer " + self.api_key
        req = urllib.request.Request(
            self.url, data=json.dumps(self.body(request)).encode(), headers=headers, method="POST"
        )
        with self.urlopen(req, timeout=self.timeout_s) as resp:
            reply = json.loads(resp.read().decode("utf-8"))
        try:
            return reply["choices"][0]["message"]["content"] or ""
        except (KeyError, IndexError, TypeError) as e:
            raise RuntimeError("unexpected reply from %s: %r" % (self.url, reply)) from e


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default="Qwen/Qwen2.5-VL-7B-Instruct")
    p.add_argument("--llm-url", help="OpenAI-compatible base URL of the decision LLM")
    p.add_argument("--llm-model", default="default")
    p.add_argument("--api-key-env", help="environment variable holding the LLM's API key")
    p.add_argument("--scene", help=".glb/.gltf scene (default: the bundled house)")
    p.add_argument("--target", default="sofa")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=500)
    p.add_argument("--log", help="write the episode to this MCAP file")
    a = p.parse_args(argv)
    mllm = load_qwen_vl(a.model)
    llm: Any = mllm
    if a.llm_url:
        key = os.environ.get(a.api_key_env) if a.api_key_env else None
        llm = OpenAICompatibleLLM(a.llm_url, a.llm_model, api_key=key)
    report = panonav.run_episode(
        scene=a.scene,
        target=a.target,
        seed=a.seed,
        log=a.log,
        mllm=mllm,
        llm=llm,
        max_steps=a.max_steps,
        progress=lambda line: print(line, file=sys.stderr),
    )
    m = report["metrics"]
    print("success %s  spl %.3f  steps %d  model calls %d" % (
        m["success"], m["spl"], m["steps"], report["model_calls"]))
    return 0 if m["success"] else 1


if __name__ == "__main__":
    sys.exit(main())
