"""PanoNav: mapless, RGB-only, zero-shot object navigation, from Python.

The navigation core is Rust (the ``panonav`` command line); this package drives it:

- :func:`run_episode` runs one episode with the same options as ``panonav run`` and returns
  the report as a dict. The multimodal parser (``mllm=``) and the decision model (``llm=``)
  are each None (the offline ground-truth parser / heuristic planner), an OpenAI-compatible
  endpoint (a base URL, or a dict with ``base_url`` and ``model``: vLLM, SGLang, llama.cpp,
  Ollama, hosted APIs), or a Python callable that receives a :class:`ModelRequest` and returns
  the answer text.
- :class:`Simulator` drives the simulator step by step: ``reset``, ``step("move_ahead")``,
  ``panorama()`` as numpy arrays, ``geodesic_distance()``, ``metrics()``.
- :func:`dot_matrix` draws the SCAFFOLD dot lattice over an image; :class:`MemoryQueue` is the
  paper's bounded FIFO memory, for agents of your own.
- :func:`evaluate` runs an episode set (native or Habitat ObjectNav) with workers, shards and
  resume into ``results.jsonl`` and returns the records; :func:`merge_results`,
  :func:`read_results` and :func:`summarize` combine and tabulate them, and
  :func:`generate_episodes` writes a set of generated houses.
- :func:`openai_messages` turns a :class:`ModelRequest` into OpenAI chat messages (images as
  data URLs) for callables that forward requests to an HTTP API of their own.

Angles are in degrees (yaw 0 looks along -Z, positive turns left), distances in metres,
images uint8 arrays of shape (height, width, 3) in RGB order.
"""

from __future__ import annotations

import base64 as _base64
import os as _os
import tempfile as _tempfile
from typing import Any, Dict, List

if "XDG_RUNTIME_DIR" not in _os.environ:
    # Mesa's drivers warn without it; a private folder keeps the output clean (as the CLI does)
    _xdg = _os.path.join(_tempfile.gettempdir(), "panonav-xdg-%d" % _os.getuid()) if hasattr(
        _os, "getuid"
    ) else None
    if _xdg is not None:
        try:
            _os.makedirs(_xdg, mode=0o700, exist_ok=True)
            _os.environ["XDG_RUNTIME_DIR"] = _xdg
        except OSError:
            pass

from ._panonav import (  # noqa: E402
    ACTIONS,
    DEFAULTS,
    MemoryQueue,
    ModelRequest,
    RenderError,
    SceneError,
    Simulator,
    __version__,
    dot_matrix,
    evaluate,
    generate_episodes,
    merge_results,
    read_results,
    run_episode,
    summarize,
)

__all__ = [
    "ACTIONS",
    "DEFAULTS",
    "MemoryQueue",
    "ModelRequest",
    "RenderError",
    "SceneError",
    "Simulator",
    "__version__",
    "dot_matrix",
    "evaluate",
    "generate_episodes",
    "merge_results",
    "openai_messages",
    "read_results",
    "run_episode",
    "summarize",
]


def openai_messages(request: ModelRequest) -> List[Dict[str, Any]]:
    """The request as OpenAI chat-completions messages.

    Text parts become ``{"type": "text", "text": ...}``, images
    ``{"type": "image_url", "image_url": {"url": "data:image/png;base64,..."}}``; a message
    with text only keeps the list form. Send them with the request's ``schema`` as
    ``response_format`` where the server supports structured output.
    """
    images = request.images
    out: List[Dict[str, Any]] = []
    for m in request.messages:
        content: List[Dict[str, Any]] = []
        for p in m["content"]:
            if p["type"] == "image":
                b64 = _base64.b64encode(images[p["index"]]).decode("ascii")
                content.append(
                    {"type": "image_url", "image_url": {"url": "data:image/png;base64," + b64}}
                )
            else:
                content.append({"type": "text", "text": p["text"]})
        out.append({"role": m["role"], "content": content})
    return out
