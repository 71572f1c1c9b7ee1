"""Type stubs of the native module built from orchestrator/py (checked against the module by
``mypy.stubtest`` in the test command)."""

VERSION: str
PROTOCOL_VERSION: int
EXIT_FINISHED: int
EXIT_BAD_INPUT: int
EXIT_INTERRUPTED: int
SPEC_SCHEMA_VERSION: int
RESULT_SCHEMA_VERSION: int
SETTINGS_VERSION: int
NUM_REGIONS: int
REGION_SITE_PREFIX: str
REGION_OBJECT_SENSOR_PREFIX: str
SMOOTHING_WINDOW: int
DEFAULT_OBJECT: str
STUDY_DENSE_UNITS: int
STUDY_LSTM_UNITS: int
EPISODE_SUFFIX: str

def settings_schema_json(section: str) -> str: ...
def resolve_settings(section: str, overrides_json: str) -> str: ...
def position_rows() -> dict[str, list[str]]: ...
def regions_json() -> str: ...
def objects_json() -> str: ...
def object_spec_json(name: str) -> str: ...
def object_shapes() -> list[str]: ...
def validate_object_spec(text: str) -> str: ...
def episode_file(epoch: int, episode: int) -> str: ...
def parse_episode_file(name: str) -> tuple[int, int] | None: ...
def checkpoint_file(epoch: int) -> str: ...
def checkpoint_epoch(name: str) -> int | None: ...
def run_layout() -> dict[str, str]: ...
def catalog_hash() -> str: ...
def resolve_regions(names: list[str]) -> list[str]: ...
def config_id(names: list[str]) -> str: ...
def build_spec_json(request_json: str) -> str: ...
def validate_spec(text: str) -> str: ...
def validate_result(text: str) -> str: ...
def encode_event(event_json: str) -> str: ...
def curve_summary_json(values: list[float]) -> str: ...
def analysis_report_json(path: str, options_json: str) -> str: ...
def analysis_importance_json(runs_json: str, options_json: str) -> str: ...
def analysis_read_scores_csv(path: str) -> str: ...
def analysis_smooth(values: list[float], window: int) -> list[float]: ...
def analysis_score(values: list[float], window: int, kind: str | None = None) -> float | None: ...

__all__ = [
    "DEFAULT_OBJECT",
    "EPISODE_SUFFIX",
    "EXIT_BAD_INPUT",
    "EXIT_FINISHED",
    "EXIT_INTERRUPTED",
    "NUM_REGIONS",
    "PROTOCOL_VERSION",
    "REGION_OBJECT_SENSOR_PREFIX",
    "REGION_SITE_PREFIX",
    "RESULT_SCHEMA_VERSION",
    "SETTINGS_VERSION",
    "SMOOTHING_WINDOW",
    "SPEC_SCHEMA_VERSION",
    "STUDY_DENSE_UNITS",
    "STUDY_LSTM_UNITS",
    "VERSION",
    "analysis_importance_json",
    "analysis_read_scores_csv",
    "analysis_report_json",
    "analysis_score",
    "analysis_smooth",
    "build_spec_json",
    "catalog_hash",
    "checkpoint_epoch",
    "checkpoint_file",
    "config_id",
    "curve_summary_json",
    "encode_event",
    "episode_file",
    "object_shapes",
    "object_spec_json",
    "objects_json",
    "parse_episode_file",
    "position_rows",
    "regions_json",
    "resolve_regions",
    "resolve_settings",
    "run_layout",
    "settings_schema_json",
    "validate_object_spec",
    "validate_result",
    "validate_spec",
]
