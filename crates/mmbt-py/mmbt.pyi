"""mmbt: behavior-tree linting, extraction, simulation and metrics (Rust, via PyO3)."""

from typing import Literal, Optional, Sequence, Tuple, TypedDict, Union

__version__: str
STUDENT_SYSTEM_PROMPT: str

class MmbtError(Exception):
    """Base class of every error mmbt raises; `code` is the diagnostic code or None."""

    code: Optional[str]

class ExtractError(MmbtError):
    """No tree could be extracted from the text."""

class UnknownTaskError(MmbtError):
    """No benchmark task has the name given."""

class SimulationError(MmbtError):
    """The episode could not be run (bad input to the simulator)."""

class InternalError(MmbtError):
    """A bug in mmbt: Rust panicked; the message says where."""

class _DiagnosticRequired(TypedDict):
    code: str
    name: str
    severity: Literal["error", "warning", "info"]
    message: str
    line: int
    column: int

class Diagnostic(_DiagnosticRequired, total=False):
    """One finding, as `bt-lint --json` prints it."""

    help: str

class LintReport(TypedDict):
    """The verdicts of one input, as `bt-lint --json` prints them."""

    id: str
    xml_valid: bool
    btcpp_valid: bool
    conformant: bool
    diagnostics: list[Diagnostic]

ExtractMode = Literal["auto", "always", "never"]

class Linter:
    """A validator for one choice of allowed actions and conditions; reuse it for many trees."""

    def __init__(self, allowed: Optional[Sequence[str]] = None, conditions: Optional[Sequence[str]] = None) -> None: ...
    def lint(self, xml: Union[str, bytes], extract: ExtractMode = "auto", id: str = "<input>") -> LintReport:
        """Judges one input as `bt-lint --json` does; see `lint`."""

def lint(
    xml: Union[str, bytes],
    allowed: Optional[Sequence[str]] = None,
    conditions: Optional[Sequence[str]] = None,
    extract: ExtractMode = "auto",
    id: str = "<input>",
) -> LintReport:
    """Judges `xml` as `bt-lint --json` would (PAL v1 library). `allowed` / `conditions`: the
    allowed actions and conditions (all of the library's when None). `extract`: "auto" (model text
    is extracted unless it starts with '<'), "always", or "never" (XML as given)."""

class SceneAnalysis(TypedDict):
    target: str
    destination: str
    expanded_instruction: str
    scene_context: str
    expected_sequence: str

class Extracted(TypedDict):
    """A tree found in model text; `text[start:end]` is where it lies."""

    xml: str
    start: int
    end: int
    scene_analysis: Optional[SceneAnalysis]

def extract(text: str) -> Extracted:
    """The tree (and the scene analysis, when well-formed) in model text; `ExtractError` when
    the text holds no tree."""

class EpisodeFailure(TypedDict):
    action: str
    obj: Optional[str]
    reason: str

class EpisodeStep(TypedDict):
    path: str
    action: str
    obj: Optional[str]
    grounded: Optional[str]
    success: bool
    short_circuit: bool
    reason: Optional[str]

class Episode(TypedDict):
    """An episode, as `bt-sim run --json --trace` prints it."""

    task: str
    success: bool
    bt_success: bool
    bt_status: Literal["SUCCESS", "FAILURE", "RUNNING"]
    outcome: str
    satisfied: list[int]
    unsatisfied: list[int]
    ticks: int
    failure: Optional[EpisodeFailure]
    load_error: Optional[str]
    aborted: bool
    error: Optional[str]
    trace: list[EpisodeStep]

class Task:
    """One benchmark task."""

    @property
    def id(self) -> str: ...
    @property
    def activity(self) -> str: ...
    @property
    def difficulty(self) -> str: ...
    @property
    def goal_conditions(self) -> int: ...
    def prompt(self, condition: Literal["cot", "zs"]) -> str: ...
    def run(
        self,
        xml: str,
        rules: Literal["omnigibson", "strict"] = "omnigibson",
        mode: Literal["reference", "btcpp"] = "reference",
        trace: bool = True,
    ) -> Episode:
        """Runs the tree on this task as `bt-sim run --json` does. A tree that does not load is a
        result (`load_error`); `SimulationError` means the episode could not be set up."""

class Suite:
    """A benchmark suite: its tasks, parsed once."""

    @staticmethod
    def behavior1k() -> Suite: ...
    def tasks(self) -> list[Task]: ...
    def task(self, name: str) -> Task:
        """By id, activity or number; `UnknownTaskError` otherwise."""
    def __len__(self) -> int: ...

class Ratio(TypedDict):
    count: int
    total: int

class MeanStd(TypedDict):
    mean: float
    std: float

class SampleScore(TypedDict):
    subset: Literal["linear", "decorator"]
    xml_valid: bool
    btcpp_valid: bool
    structural_match: bool
    jaccard: float
    time: Optional[float]

class OfflineSummary(TypedDict):
    n: int
    xml_valid: Ratio
    btcpp_valid: Ratio
    structural: Ratio
    structural_of_btcpp: Ratio
    jaccard_valid: Optional[MeanStd]
    jaccard_all: Optional[MeanStd]
    time: Optional[MeanStd]

class OfflineMetrics(TypedDict):
    scores: list[SampleScore]
    all: OfflineSummary
    linear: OfflineSummary
    decorator: OfflineSummary

def offline_metrics(
    references: Sequence[str],
    predictions: Sequence[Optional[str]],
    subsets: Optional[Sequence[Optional[str]]] = None,
    times: Optional[Sequence[Optional[float]]] = None,
    tags: Literal["paper", "reference"] = "paper",
) -> OfflineMetrics:
    """Scores predictions (model text or XML; None: no output) against reference trees."""

class SimSummary(TypedDict):
    tasks: int
    attempts: int
    bt_valid: Ratio
    sr: Ratio
    pass_any: Ratio
    pass_unbiased: Optional[MeanStd]
    k: int

def sim_metrics(attempts: Sequence[Tuple[str, int, bool, bool]], k: int = 3) -> SimSummary:
    """SR, Pass@k and BT-valid over `(task, attempt, success, bt_valid)` tuples."""

def pass_at_k(n: int, c: int, k: int) -> Optional[float]:
    """The unbiased Pass@k estimate; None when undefined."""

def episode_prompt(instruction: str, actions: Sequence[str], conditions: Sequence[str] = ...) -> str:
    """The per-episode prompt (`Instruction:`, `Allowed Actions:`, optional `Allowed Conditions:`)."""

def student_user_text(episode_prompt: str) -> str:
    """The training user text: system prompt, blank line, episode prompt."""

def signature(id: str) -> str:
    """`ID(param, ...)` as the prompts list a PAL v1 primitive."""
