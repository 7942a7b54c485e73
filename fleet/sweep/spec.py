"""A sweep file: a base experiment, axes of values, and the maps to draw (pure).

    name: fig08-kappa-n
    base: ../paper/fig08_circle_complete.yaml      # relative to this file
    set: {duration_s: 150}                         # fixed changes to the base (dotted paths too)
    axes:                                          # the grid is their product
      kappa: [0.01, 0.02, 0.05, 0.1]               # a list of values
      n: {from: 3, to: 12, num: 4}                 # evenly spaced (integers stay integers)
      seed: {count: 10}                            # seeds 0..9 (or {from: 100, count: 10})
    heatmaps: [[kappa, n]]                         # success and settling maps over two axes
    polygons: kappa                                # ring polygon outcomes split by this axis

An axis is a dotted path into the experiment (law.kappa, sensing.fov_deg, topology, ...) or
one of the short names of ALIASES. Every grid point is validated as an experiment before
anything runs; an invalid one is reported with its values and the field, and nothing runs.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator, model_validator

from fleet.config import Experiment
from fleet.config_io import load_experiment, load_yaml, locate_law, parse_experiment, set_path, validate_strict
from fleet.errors import ConfigError

ALIASES = {
    "seed": "seed", "n": "robots.count", "kappa": "law.kappa", "omega0": "law.omega0", "kappa_p": "avoidance.kappa_p",
    "d0": "avoidance.d0", "avoidance": "avoidance.enabled", "speed": "robots.speed", "graph": "topology",
    "noise": "noise.enabled", "range": "sensing.range", "fov": "sensing.fov_deg", "fov_deg": "sensing.fov_deg",
    "occlusion": "sensing.occlusion", "heading": "robots.random.heading", "law": "law.name",
    "safety": "safety.enabled", "radius": "robots.radius", "margin": "safety.margin",
    "filter": "safety",  # a whole safety mapping a value: bare law, brake-only filter, steering filter
}
MAX_ROWS = 100_000  # each point is validated as an experiment before anything runs (~0.1 ms a point)


class Spaced(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    from_: float = Field(alias="from")
    to: float
    num: int = Field(ge=1, le=10_000)
    log: bool = False

    @model_validator(mode="after")
    def _log_positive(self):
        if self.log and (self.from_ <= 0 or self.to <= 0):
            raise ValueError(f"log spacing needs from and to > 0 (got from {self.from_:g}, to {self.to:g})")
        return self

    def values(self) -> list:
        if self.num == 1:
            return [self.from_]
        if self.log:
            if self.from_ <= 0 or self.to <= 0:
                raise ValueError("log spacing needs from and to > 0")
            a, b = math.log(self.from_), math.log(self.to)
            vals = [math.exp(a + (b - a) * k / (self.num - 1)) for k in range(self.num)]
        else:
            vals = [self.from_ + (self.to - self.from_) * k / (self.num - 1) for k in range(self.num)]
        whole = all(float(v).is_integer() for v in (self.from_, self.to)) and all(
            abs(v - round(v)) < 1e-9 for v in vals)
        return [int(round(v)) for v in vals] if whole else [round(v, 12) for v in vals]


class Seeds(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    count: int = Field(ge=1, le=100_000)
    from_: int = Field(0, alias="from", ge=0)

    def values(self) -> list:
        return list(range(self.from_, self.from_ + self.count))


class SweepSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_-]*$", max_length=64)
    description: str = ""
    base: str = Field(description="the base experiment YAML, relative to the sweep file")
    set: dict[str, Any] = Field(default_factory=dict, description="fixed changes to the base, by dotted path")
    axes: dict[str, list | Spaced | Seeds] = Field(min_length=1, description="axis -> values")
    heatmaps: list[tuple[str, str]] = Field(default_factory=list, description="pairs of axes to map")
    polygons: str | None = Field(None, description="the axis to split the ring polygon outcomes by "
                                                   "(default: the first axis that is not seed)")

    @field_validator("axes")
    @classmethod
    def _axes(cls, axes):
        for name, v in axes.items():
            if isinstance(v, list) and not v:
                raise ValueError(f"axis {name!r} has no values")
        paths = [path_of(a) for a in axes]
        if len(set(paths)) != len(paths):
            raise ValueError("two axes name the same field")
        return axes

    @model_validator(mode="after")
    def _maps(self):
        for pair in self.heatmaps:
            for a in pair:
                if a not in self.axes:
                    raise ValueError(f"heatmaps: {a!r} is not an axis (axes: {', '.join(self.axes)})")
            if pair[0] == pair[1]:
                raise ValueError(f"heatmaps: {list(pair)} maps an axis against itself")
        if self.polygons is not None and self.polygons not in self.axes:
            raise ValueError(f"polygons: {self.polygons!r} is not an axis (axes: {', '.join(self.axes)})")
        return self

    def values(self) -> dict[str, list]:
        return {a: (v if isinstance(v, list) else v.values()) for a, v in self.axes.items()}


def path_of(axis: str) -> str:
    return ALIASES.get(axis, axis)


def row_id(base_doc: dict, params: dict) -> str:
    """A stable id of one grid point: the same base and values give the same id (resume)."""
    return _row_id(json.dumps(base_doc, sort_keys=True, default=str), params)


class Point(BaseModel):
    model_config = ConfigDict(frozen=True)
    id: str
    params: dict[str, Any]
    experiment: dict  # the experiment as a validated mapping (JSON-ready)


def load_sweep(path) -> tuple[SweepSpec, list[Point]]:
    """The sweep and every grid point, each validated as an experiment (ConfigError naming the
    file, the point's values and the field otherwise)."""
    path = Path(path)
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    spec = validate_strict(SweepSpec, data, str(path))
    base = _load_base(path, spec.base)
    base_dir = _base_path(path, spec.base).parent  # where a custom law's module is looked up
    doc = base.model_dump(mode="json")
    try:
        for p, v in spec.set.items():
            set_path(doc, path_of(p), v, "set")
        for a in spec.axes:
            set_path(copy.deepcopy(doc), path_of(a), None)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    parse_experiment(doc, f"{path}: set")
    try:
        values = spec.values()
    except (ValueError, OverflowError) as exc:
        raise ConfigError(f"{path}: axes: {exc}") from None
    total = math.prod(len(v) for v in values.values())
    if total > MAX_ROWS:
        raise ConfigError(f"{path}: the grid has {total:,} points, more than {MAX_ROWS:,}")
    points = []
    base_text = json.dumps(doc, sort_keys=True, default=str)
    # the seed enters no rule that ties fields together: points that differ only in their seed
    # are validated once, and each seed alone against its bounds (a grid of 100 000 points in
    # seconds, not a minute)
    seeded = [a for a in values if path_of(a) == "seed"]
    validated: dict[str, dict] = {}
    for combo in itertools.product(*values.values()):
        params = dict(zip(values, combo))
        key = json.dumps({a: v for a, v in params.items() if a not in seeded}, sort_keys=True, default=str)
        template = validated.get(key)
        if template is None:
            d = copy.deepcopy(doc)
            for a, v in params.items():
                set_path(d, path_of(a), v)
            where = f"{path}: point {json.dumps(params)}"
            law = d.get("law") if isinstance(d.get("law"), dict) else {}
            if law.get("function") != (doc.get("law") or {}).get("function"):  # another module: found anew
                law.update(file=None, sha256=None)
            exp = parse_experiment(d, where)
            if exp.law.name == "custom":  # its params against the callable, and the probe call
                exp = locate_law(exp, base_dir, where)
            template = validated[key] = exp.model_dump(mode="json")
            experiment = template
        else:
            seed = params[seeded[0]]
            try:
                _SEED.validate_python(seed, strict=True)
            except ValidationError as exc:
                raise ConfigError(f"{path}: point {json.dumps(params)}: seed: {exc.errors()[0]['msg']}") from None
            experiment = {**template, "seed": seed}
        points.append(Point(id=_row_id(base_text, params), params=params, experiment=experiment))
    return spec, points


_SEED = TypeAdapter(Annotated[int, *Experiment.model_fields["seed"].metadata])  # the seed field's type and bounds


def _row_id(base_text: str, params: dict) -> str:
    """row_id from the base document's JSON, made once per sweep (the text json.dumps gives the
    whole {"base", "params"} mapping, so ids stay those of earlier journals)."""
    text = f'{{"base": {base_text}, "params": {json.dumps(params, sort_keys=True, default=str)}}}'
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _base_path(path: Path, base: str) -> Path:
    return Path(base) if Path(base).is_absolute() else path.parent / base


def _load_base(path: Path, base: str) -> Experiment:
    """The base experiment, relative to the sweep file's folder (``../`` is allowed: the shipped
    sweeps share configs/paper/; an absolute path is taken as given). Errors name the sweep
    file and the field ``base``, whatever is wrong with it."""
    target = _base_path(path, base)
    if not target.exists():
        raise ConfigError(f"{path}: base: {base!r} does not exist (looked for {target})")
    if not target.is_file():
        raise ConfigError(f"{path}: base: {base!r} is not a regular file")
    if target.resolve() == path.resolve():
        raise ConfigError(f"{path}: base: {base!r} is this sweep file itself")
    data = load_yaml(target)
    if isinstance(data, dict) and "axes" in data:
        raise ConfigError(f"{path}: base: {base!r} is a sweep file; give an experiment")
    try:
        return load_experiment(target, data)
    except ConfigError as exc:
        raise ConfigError("\n".join(f"{path}: base: {line}" for line in str(exc).splitlines())) from None


def experiment_of(point: Point) -> Experiment:
    return parse_experiment(point.experiment, f"sweep point {point.id}")
