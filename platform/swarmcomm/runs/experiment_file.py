"""The schema of an experiment file (``experiments/NAME.toml``), declared once.

`read_experiment_file` parses a file and checks it against `ExperimentFile`; every error names
the file and the field (``grid.wheels``, ``arms.x.wheels``, ``seeds``) in one line. The values
of the config fields themselves (a protocol's name, a history of 0) are checked when the cells
are built, by `TrainConfig`.
"""

import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from swarmcomm.learn import BUDGETS, TrainConfig
from swarmcomm.learn.devices import PLACEMENT_FIELDS, check_device_name


class ExperimentError(ValueError):
    """A malformed experiment file; the message names the file and the field."""


# The fields a grid axis, an override or an arm may set: what a cell is, but its seed (the
# sweep's seeds) and where it trains (top-level placement fields).
CONFIG_FIELDS = sorted({f.name for f in fields(TrainConfig)} - {"seed", *PLACEMENT_FIELDS})


class ExperimentFile(BaseModel):
    """An experiment file: a grid (with optional overrides and arms) or an include list."""

    model_config = ConfigDict(extra="forbid", strict=True)

    description: str = Field("", description="a string")
    budget: str = Field("paper", description=f"one of {', '.join(BUDGETS)}")
    seeds: int = Field(1, description="an integer >= 1")
    grid: dict[str, list[Any]] = Field({}, description="a table of lists")
    overrides: dict[str, Any] = Field({}, description="a table")
    arms: dict[str, dict[str, Any]] = Field({}, description="a table of tables ([arms.NAME])")
    baseline: str | None = Field(None, description="the name of an arm or variant")
    include: list[str] | None = Field(None, description="a non-empty list of sweep names")
    imports: list[str] = Field([], description="a list of module names")
    device: str | None = Field(None, description="a device name")
    rollout_device: str | None = Field(None, description="a device name")

    @field_validator("budget")
    @classmethod
    def _known_budget(cls, value: str) -> str:
        if value not in BUDGETS:
            raise ValueError(f"field 'budget' is {value!r}; allowed: {', '.join(BUDGETS)}")
        return value

    @field_validator("seeds")
    @classmethod
    def _positive_seeds(cls, value: int) -> int:
        if value < 1:
            raise ValueError(f"field 'seeds' must be an integer >= 1, got {value!r}")
        return value

    @field_validator("grid")
    @classmethod
    def _grid_axes(cls, grid: dict[str, list]) -> dict[str, list]:
        for axis, values in grid.items():
            _check_config_field("grid", axis)
            if not values:
                raise ValueError(f"field 'grid.{axis}' must be a non-empty list")
        return grid

    @field_validator("overrides")
    @classmethod
    def _override_fields(cls, overrides: dict[str, Any]) -> dict[str, Any]:
        for name in overrides:
            _check_config_field("overrides", name)
        return overrides

    @field_validator("arms")
    @classmethod
    def _arm_fields(cls, arms: dict[str, dict]) -> dict[str, dict]:
        for arm, settings in arms.items():
            for name in settings:
                _check_config_field(f"arms.{arm}", name)
        return arms

    @field_validator("include")
    @classmethod
    def _non_empty_include(cls, include: list[str] | None) -> list[str] | None:
        if include is not None and not include:
            raise ValueError("field 'include' must be a non-empty list of sweep names")
        return include

    @field_validator("device", "rollout_device")
    @classmethod
    def _device_name(cls, value: str | None, info) -> str | None:
        if value is not None:
            try:
                check_device_name(value)
            except ValueError as error:
                raise ValueError(f"field {info.field_name!r}: {error}") from None
        return value

    @model_validator(mode="after")
    def _grid_or_include(self) -> "ExperimentFile":
        if self.include is not None and (self.grid or self.arms or self.baseline is not None):
            raise ValueError("give either 'include' or 'grid'/'arms', not both")
        return self


def _check_config_field(table: str, name: str) -> None:
    if name in PLACEMENT_FIELDS:
        raise ValueError(
            f"field '{table}.{name}' says where cells train, not what they are; "
            f'give it at the top level ({name} = "cuda") or with --{name.replace("_", "-")}'
        )
    if name not in CONFIG_FIELDS:
        raise ValueError(
            f"field '{table}.{name}' is not a config field; allowed: {', '.join(CONFIG_FIELDS)}"
        )


def read_experiment_file(path: Path) -> ExperimentFile:
    """Parse and check the experiment file ``path`` (ExperimentError naming file and field)."""
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ExperimentError(f"{path}: not valid TOML: {error}") from None
    try:
        return ExperimentFile.model_validate(data)
    except ValidationError as error:
        raise ExperimentError(f"{path}: {_first_problem(error)}") from None


def _first_problem(error: ValidationError) -> str:
    """One line for a failed validation: unknown fields, else the first field's problem."""
    problems = error.errors()
    unknown = [str(p["loc"][0]) for p in problems if p["type"] == "extra_forbidden"]
    if unknown:
        allowed = ", ".join(ExperimentFile.model_fields)
        return f"unknown field(s) {sorted(unknown)}; allowed: {allowed}"
    problem = problems[0]
    if problem["type"] == "value_error":  # our own validators: the message says it all
        return str(problem["ctx"]["error"])
    loc = [str(part) for part in problem["loc"]]
    name = loc[0]
    if len(loc) > 1 and name in ITEM_SHAPES:  # an entry of a table or list: grid.task
        return f"field {'.'.join(loc[:2])!r} must be {ITEM_SHAPES[name]}, got {problem['input']!r}"
    shape = ExperimentFile.model_fields[name].description
    return f"field {name!r} must be {shape}, got {problem['input']!r}"


# What each entry of a table or list field must be (the field's own shape is its description).
ITEM_SHAPES = {"grid": "a non-empty list of values"}
