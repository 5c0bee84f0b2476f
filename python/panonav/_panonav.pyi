"""Type stubs of the native module panonav._panonav (the Rust core)."""

from os import PathLike
from typing import (
    Any,
    Callable,
    Dict,
    Iterator,
    List,
    Literal,
    Mapping,
    Optional,
    Protocol,
    Sequence,
    Tuple,
    Union,
    overload,
)

import numpy as np
import numpy.typing as npt

__version__: str
ACTIONS: List[str]
# the defaults the CLI's flags and these functions share, by option name
DEFAULTS: Dict[str, Any]

StrPath = Union[str, "PathLike[str]"]
Point = Union[Tuple[float, float], Tuple[float, float, float], Sequence[float]]

class SceneError(RuntimeError):
    """A scene file could not be used: not glTF, unsupported extension, no triangles, bad sidecar."""

class RenderError(RuntimeError):
    """The headless renderer failed (no GPU or software rasteriser, or a device error)."""

class ModelRequest:
    """One request to a Python model backend."""

    def __init__(
        self,
        prompt: str,
        images: Optional[Sequence[npt.NDArray[np.uint8]]] = None,
        *,
        purpose: str = "decision",
        system: Optional[str] = None,
        schema: Optional[Mapping[str, Any]] = None,
        schema_name: Optional[str] = None,
    ) -> None: ...
    @property
    def purpose(self) -> str:
        """'local:<direction>', 'global', 'decision' or 'onestep' (repairs keep theirs)."""
    @property
    def prompt(self) -> str:
        """Every text part of every message, joined (messages by a blank line)."""
    @property
    def messages(self) -> List[Dict[str, Any]]:
        """[{"role", "content": [{"type": "text", "text"} | {"type": "image", "index"}]}]."""
    @property
    def images(self) -> List[bytes]:
        """The images as PNG bytes, in message order."""
    @property
    def num_images(self) -> int: ...
    def arrays(self) -> List[npt.NDArray[np.uint8]]:
        """The images as uint8 arrays (height, width, 3), RGB order."""
    @property
    def schema(self) -> Optional[Dict[str, Any]]:
        """The JSON Schema the answer must follow, or None."""
    @property
    def schema_name(self) -> Optional[str]: ...

class ChatCallable(Protocol):
    def __call__(self, request: ModelRequest) -> Union[str, Dict[str, Any]]: ...

class ChatObject(Protocol):
    def chat(self, request: ModelRequest) -> Union[str, Dict[str, Any]]: ...

Backend = Union[None, str, Mapping[str, Any], ChatCallable, ChatObject]

def run_episode(
    scene: Optional[StrPath] = None,
    target: str = "sofa",
    seed: int = 0,
    start: Optional[Point] = None,
    yaw: float = 0.0,
    log: Optional[StrPath] = None,
    mllm: Backend = None,
    llm: Backend = None,
    *,
    min_distance: float = 3.0,
    z_up: bool = False,
    cell: float = 0.05,
    navmesh: Optional[StrPath] = None,
    progress: Optional[Callable[[str], Any]] = None,
    views: int = 6,
    memory: int = 5,
    memory_policy: Literal["when-full", "always", "never"] = "when-full",
    one_step: bool = False,
    max_steps: int = 500,
    rig_360: bool = False,
    success: Optional[Literal["habitat", "pixnav"]] = None,
    success_distance: Optional[float] = None,
    sliding: bool = False,
    prompts: Optional[StrPath] = None,
    on_model_failure: str = "skip",
    goal_steps: int = 64,
    approach_steps: int = 24,
    forward_steps: int = 6,
    stop_distance: float = 0.6,
    max_goal: float = 2.5,
) -> Dict[str, Any]:
    """Runs one navigation episode and returns its report as a dict."""

def dot_matrix(
    image: npt.NDArray[np.uint8], rows: int = 6, cols: int = 6
) -> npt.NDArray[np.uint8]:
    """Draws the SCAFFOLD dot matrix over an RGB image (a new array)."""

def evaluate(
    episodes: StrPath,
    out_dir: StrPath,
    *,
    mllm: Backend = None,
    llm: Backend = None,
    variant: str = "default",
    repeats: Optional[int] = None,
    workers: int = 1,
    shard: Union[None, str, Tuple[int, int]] = None,
    write_logs: bool = False,
    resume: bool = True,
    escape_radius: float = 2.0,
    cell: float = 0.05,
    navmesh: Optional[StrPath] = None,
    scenes_dir: Optional[StrPath] = None,
    num_episode_sample: Optional[int] = None,
    habitat_seed: int = 100,
    habitat_file_order: bool = False,
    ablation: Union[None, str, Sequence[Literal["views", "decoupling", "memory"]]] = None,
    deadlock_test: bool = False,
    progress: Optional[Callable[[Dict[str, Any]], Any]] = None,
    **options: Any,
) -> List[Dict[str, Any]]:
    """Runs an episode set; returns the records written in this run.

    out_dir is locked for the run (an OS lock on out_dir/.lock): while another evaluation
    writes there, this raises BlockingIOError at once, naming the holder (pid, host, since).
    Records are dicts; NaN and infinite numbers in them are the strings "NaN", "inf", "-inf".
    """

def merge_results(paths: Sequence[StrPath]) -> List[Dict[str, Any]]:
    """Merges results files or folders (shards); the last record of each run wins. A path
    that does not exist or holds no results file is an error (OSError)."""

def read_results(path: StrPath) -> List[Dict[str, Any]]:
    """The records of a results.jsonl (or of a folder holding one)."""

def summarize(
    records: Sequence[Mapping[str, Any]], by: Literal["category", "variant"] = "category"
) -> Dict[str, Any]:
    """Overall and per-group rows: SR, SPL, DTS, escape rate, steps, calls, tokens, time,
    model_failures (failed/repaired/retried calls, parse and decision fallbacks), parser,
    decider and ground_truth (either leg is the simulator's ground truth)."""

def generate_episodes(
    out_dir: StrPath,
    *,
    seed: int = 0,
    houses: int = 1,
    episodes_per_house: int = 5,
    min_distance: float = 3.0,
    furnished: Optional[StrPath] = None,
    deadlock: bool = False,
) -> str:
    """Writes generated houses and their episodes.json into out_dir; returns its path."""

class Simulator:
    """A scene with its collision world and navigable grid, an agent and an optional target."""

    def __init__(
        self,
        scene: Optional[StrPath] = None,
        target: Optional[str] = None,
        seed: int = 0,
        start: Optional[Point] = None,
        yaw: Optional[float] = None,
        *,
        min_distance: float = 0.0,
        success: Optional[Literal["habitat", "pixnav"]] = None,
        success_distance: Optional[float] = None,
        z_up: bool = False,
        cell: float = 0.05,
        embodiment: Optional[Mapping[str, Any]] = None,
        navmesh: Optional[StrPath] = None,
    ) -> None: ...
    def reset(
        self,
        seed: Optional[int] = None,
        start: Optional[Point] = None,
        yaw: Optional[float] = None,
    ) -> Dict[str, Any]: ...
    def step(self, action: str) -> Dict[str, Any]: ...
    def run_actions(self, actions: Union[str, Sequence[str]]) -> List[Dict[str, Any]]: ...
    @overload
    def panorama(
        self, views: int = 6, ground_truth: Literal[False] = False
    ) -> List[npt.NDArray[np.uint8]]: ...
    @overload
    def panorama(self, views: int, ground_truth: Literal[True]) -> List[Dict[str, Any]]: ...
    @overload
    def panorama(self, *, ground_truth: Literal[True]) -> List[Dict[str, Any]]: ...
    @property
    def pose(self) -> Dict[str, Any]: ...
    @property
    def steps(self) -> int: ...
    @property
    def target(self) -> Optional[str]: ...
    def geodesic_distance(self, point: Optional[Point] = None) -> float: ...
    def distance_to_target(self, point: Optional[Point] = None) -> float: ...
    def metrics(self) -> Dict[str, Any]: ...
    @property
    def categories(self) -> List[str]: ...
    @property
    def objects(self) -> List[Dict[str, Any]]: ...
    @property
    def rooms(self) -> List[Dict[str, Any]]: ...
    @property
    def bounds(self) -> Dict[str, List[float]]: ...
    @property
    def embodiment(self) -> Dict[str, Any]: ...
    @property
    def renderer(self) -> str: ...

class MemoryQueue:
    """A bounded FIFO of Python objects (the paper's memory Q_t)."""

    def __init__(self, capacity: int) -> None: ...
    def push(self, entry: Any) -> Any: ...
    def items(self) -> List[Any]: ...
    @property
    def is_full(self) -> bool: ...
    @property
    def capacity(self) -> int: ...
    @property
    def newest(self) -> Any: ...
    @property
    def oldest(self) -> Any: ...
    def clear(self) -> None: ...
    def __len__(self) -> int: ...
    def __iter__(self) -> Iterator[Any]: ...
