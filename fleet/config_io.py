"""Experiments in and out: YAML files, mappings, and the MCAP ``fleet.config`` record.

``load_experiment`` turns any problem into a ``ConfigError`` whose one-line message names the
file and the dotted field path (one line per error); duplicate keys, aliases, binary or
oversize input are refused before validation.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import re
import typing
from pathlib import Path

import yaml
from pydantic import BaseModel, ValidationError

from fleet import __version__
from fleet.config import MAX_CONFIG_BYTES, SIM_ONLY_LAWS, Experiment, resolve
from fleet.errors import ConfigError


MAX_ERROR_LINES = 20


def _format_loc(loc) -> str:
    return ".".join(str(p) for p in loc) or "(top level)"


def config_error(exc: ValidationError, source: str, model=None, data=None) -> ConfigError:
    """A pydantic failure as a ConfigError: one line per error, naming source and field, in
    the words of the file's author (an unknown key and the nearest known one, a value and the
    nearest allowed one)."""
    lines = list(dict.fromkeys(f"{source}: {_format_loc(_loc_as_written(err['loc'], data))}: {_message(err, model)}"
                               for err in exc.errors()))
    if len(lines) > MAX_ERROR_LINES:  # a file of 50 000 bad edges is one problem said 50 000 times
        lines = lines[:MAX_ERROR_LINES] + [f"{source}: ... and {len(lines) - MAX_ERROR_LINES} more errors"]
    return ConfigError("\n".join(lines))


def _message(err: dict, model) -> str:
    loc = err["loc"]
    if err["type"] == "extra_forbidden" and loc:
        key = str(loc[-1])
        near = difflib.get_close_matches(key, _fields_at(model, loc[:-1]), n=1, cutoff=0.6)
        return f"unknown key `{key}`" + (f" (did you mean `{near[0]}`?)" if near else "")
    if err["type"] == "literal_error" and isinstance(err.get("input"), str):
        allowed = re.findall(r"'([^']*)'", str(err.get("ctx", {}).get("expected", "")))
        near = difflib.get_close_matches(err["input"], allowed, n=1, cutoff=0.6)
        return (f"{err['input']!r} is not one of {', '.join(allowed)}"
                + (f" (did you mean {near[0]!r}?)" if near else ""))
    msg = err["msg"].removeprefix("Value error, ")
    given = err.get("input")
    if err["type"].endswith(("_parsing", "_type")) and isinstance(given, (str, int, float, bool)) \
            and len(repr(given)) <= 60:
        msg += f" (got {given!r})"  # what the author wrote, as YAML read it
    return msg


def _fields_at(model, loc) -> list[str]:
    """The field names of the model found at loc inside ``model`` ([] when unknown)."""
    def models_in(tp):
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            return [tp]
        return [m for a in typing.get_args(tp) for m in models_in(a)]

    current = [model] if model is not None else []
    for part in loc:
        if isinstance(part, int):
            continue  # a list index: the same element model
        nxt = []
        for m in current:
            f = m.model_fields.get(part)
            if f is not None:
                nxt += models_in(f.annotation)
        current = nxt
    return [name for m in current for name in m.model_fields]


def _loc_as_written(loc, data):
    """A field the file wrote in a shorthand is named as written: ``topology: rign`` is an error
    of ``topology``, not of a ``topology.kind`` the author never wrote."""
    if len(loc) == 2 and loc[1] == "kind" and isinstance(data, dict) and isinstance(data.get(loc[0]), str):
        return loc[:1]
    return loc


def _not_json(value):
    raise TypeError(f"a YAML {type(value).__name__} ({value!r:.40}) is not a config value; quote it if it is text")


def validate_strict(model, data, source: str):
    """Validate a mapping read from a file as ``model`` with no type coercion, as the wire
    models are: a string is not a number ("0.02"), a bool not a count or a number, "no" not a
    bool. Validation goes through JSON, whose strict mode still takes a list for a tuple and
    an integer for a float, as YAML writes them. ConfigError names source and field."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping at the top level, got {type(data).__name__}")
    try:
        text = json.dumps(data, default=_not_json)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: {exc}") from None
    try:
        return model.model_validate_json(text, strict=True)
    except ValidationError as exc:
        raise config_error(exc, source, model, data) from None


def parse_experiment(data, source: str = "<config>") -> Experiment:
    """Validate a mapping as an Experiment, strictly (validate_strict); ConfigError names source
    and field on failure, one line per error."""
    return validate_strict(Experiment, data, source)


def check_runnable(exp: Experiment, source: str = "<config>") -> None:
    """fleet run runs only the vision laws: the heading laws need what no robot measures."""
    why = SIM_ONLY_LAWS.get(exp.law.name)
    if why is not None:
        raise ConfigError(f"{source}: law.name: {exp.law.name} is for fleet sim only: {why}; "
                          f"fleet run takes parallel-vision (18) or circular-vision (19)")


def with_overrides(exp: Experiment, source: str = "override", **fields) -> Experiment:
    """A copy with some top-level fields replaced, validated again (model_copy would not)."""
    return parse_experiment({**exp.model_dump(mode="json"), **fields}, source)


class _NoDuplicates:
    """A loader mixin that refuses duplicate keys (no silent override)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: let the base class say so
                break
            if duplicate:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


class _Loader(_NoDuplicates, yaml.SafeLoader):
    """safe_load that refuses duplicate keys and aliases (no silent override, no alias bombs)."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.constructor.ConstructorError(None, None, "YAML aliases (*name) are not allowed",
                                                    event.start_mark)
        return super().compose_node(parent, index)


if getattr(yaml, "__with_libyaml__", False):
    class _CLoader(_NoDuplicates, yaml.CSafeLoader):  # noqa: N801 - libyaml's parser, 20x faster
        """libyaml's safe loader with the duplicate-key check; used only on text without anchors
        (its composer is in C, so _Loader's alias refusal cannot hook it; no anchor, no alias)."""
else:
    _CLoader = None

# YAML 1.1 (PyYAML) reads 1e-9 (no dot) as a string, YAML 1.2 and JSON as a number: so do we, or
# `kappa: 1e-9` in a file, and the resolved.json pydantic writes, would fail as "not a number"
_EXPONENT = re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$")
for _cls in (_Loader, _CLoader):
    if _cls is not None:
        _cls.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT, list("-+0123456789"))

_ANCHOR = re.compile(r"(?:^|[\s\[{,:?-])&")  # what could start an anchor (strings too: then the slow path)


def set_path(doc: dict, path: str, value, field: str = "axis") -> None:
    """Set a dotted path in a config mapping, creating mappings on the way. robots.count
    replaces explicit ids and poses (a new n draws new poses); a sensing field creates the
    sensing block."""
    parts = path.split(".")
    node = doc
    for p in parts[:-1]:
        if node.get(p) is None:
            node[p] = {}
        if not isinstance(node[p], dict):
            raise ConfigError(f"{field} {path}: {p} is not a mapping in the base experiment")
        node = node[p]
    node[parts[-1]] = value
    if path == "robots.count":
        node.pop("ids", None)
        if node.get("poses") is not None:
            node.pop("poses")


def apply_sets(data, sets) -> dict:
    """The experiment mapping with each ``--set PATH=VALUE`` applied (PATH dotted, as a sweep's
    ``set``; VALUE read as YAML: 0.1, true, ring, [1, 2]); ConfigError on a malformed one."""
    if not isinstance(data, dict):
        return data
    data = json.loads(json.dumps(data, default=_not_json))
    for item in sets:
        path, eq, text = item.partition("=")
        if not eq or not path.strip():
            raise ConfigError(f"--set {item!r}: give PATH=VALUE, e.g. --set safety.enabled=false")
        try:
            value = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
        except yaml.YAMLError:
            raise ConfigError(f"--set {item!r}: the value is not YAML") from None
        set_path(data, path.strip(), value, "--set")
    return data


def locate_law(exp: Experiment, beside, source: str = "<config>") -> Experiment:
    """A custom law found and pinned: its source file (beside the experiment ``beside``, then on
    sys.path; a ``law.file`` given is taken relative to ``beside``) and its sha256 set, its
    params checked against the callable's signature, and the callable probed on the first
    measurements (fleet.control.custom.probe). ConfigError naming ``source`` and the field."""
    law = exp.law
    if law.name != "custom":
        return exp
    from fleet.control import custom

    try:
        if law.file is not None:
            file = Path(law.file) if beside is None else Path(beside) / law.file
            if not file.is_file():
                raise ConfigError(f"law.file: {file} is not a file")
            file = file.resolve()
        else:
            file = custom.locate(law.function, None if beside is None else Path(beside))
        sha = custom.sha256_of(file)
        if law.sha256 is not None and law.sha256 != sha:
            raise ConfigError(f"law.sha256: {file} has sha256 {sha}, not the {law.sha256} the experiment pins")
        exp = exp.model_copy(update={"law": law.model_copy(update={"file": str(file), "sha256": sha})})
        check_law(exp)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    return exp


def check_law(exp: Experiment) -> None:
    """A located custom law's callable, its params and its probe call (ConfigError)."""
    from fleet.control import custom

    fn = custom.load(exp.law)
    custom.check_params(fn, exp.law)
    r = resolve(exp)
    poses = r.robots.poses
    custom.probe(fn, exp.law, r.robots.id_list(), [(q.x, q.y) for q in poses], [q.theta for q in poses],
                 exp.graph().adjacency(), exp.robots.speed)


def load_experiment(path, data=None, sets=()) -> Experiment:
    """Read and validate a YAML experiment file (UTF-8 text, at most 1 MiB), including drawing
    its random initial poses, so a placement that cannot be drawn names the file too. ``data``:
    the file already read by load_yaml (it is then not parsed twice); ``sets``: --set overrides."""
    data = load_yaml(path) if data is None else data
    beside = Path(path).parent  # where a custom law's module is looked up first
    if sets:
        data = apply_sets(data, sets)
        path = f"{path} (with --set {' '.join(sets)})"
    exp = parse_experiment(data, str(path))
    try:
        resolve(exp)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return locate_law(exp, beside, str(path))


def load_yaml(path):
    """Read a YAML file safely (UTF-8 text, at most 1 MiB, no duplicate keys or aliases);
    ConfigError naming the file otherwise."""
    path = Path(path)
    if path.exists() and not path.is_file():  # a FIFO or a device would block or never end
        raise ConfigError(f"{path}: not a regular file: an experiment is a YAML text file")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_CONFIG_BYTES} bytes: not an experiment file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start}): an experiment is a YAML text file") from None
    if "\x00" in text:
        raise ConfigError(f"{path}: binary data (a NUL byte): an experiment is a YAML text file")
    try:
        fast = _CLoader is not None and _ANCHOR.search(text) is None
        data = yaml.load(text, Loader=_CLoader if fast else _Loader)  # noqa: S506 - SafeLoader subclasses
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        problem = getattr(exc, "problem", None)
        raise ConfigError(f"{path}: not valid YAML{where}" + (f": {problem}" if problem else "")) from None
    except RecursionError:
        raise ConfigError(f"{path}: YAML nested too deeply") from None
    return data


def config_metadata(exp: Experiment) -> dict[str, str]:
    """The MCAP ``fleet.config`` metadata record: resolved config as JSON, plus version."""
    exp = resolve(exp)
    g = exp.graph()
    doc = {
        "experiment": exp.model_dump(mode="json"),
        "ids": exp.robots.id_list(),
        "edges": [list(e) for e in g.edges],
        "directed": g.directed,
        "criterion": exp.criterion_kind(),
    }
    return {"json": json.dumps(doc, sort_keys=True), "version": __version__}


LAW_ATTACHMENT = "law/"  # a custom law's source is attached as law/<file name>


def attachments(exp: Experiment, yaml_text: bytes | str | None) -> list[tuple[str, bytes, str]]:
    """A recording's attachments (name, bytes, media type): the experiment YAML as given, and a
    custom law's source file, whose sha256 fleet.config carries (law.sha256), so the run can be
    re-analysed and replayed from the file alone."""
    out = []
    if yaml_text:
        out.append(("experiment.yaml", yaml_text.encode() if isinstance(yaml_text, str) else bytes(yaml_text),
                    "application/yaml"))
    law = exp.law
    if law.name == "custom" and law.file is not None:
        src = Path(law.file).read_bytes()
        if law.sha256 is not None and hashlib.sha256(src).hexdigest() != law.sha256:
            raise ConfigError(f"law.file: {law.file} changed since the experiment was loaded (sha256)")
        out.append((LAW_ATTACHMENT + Path(law.file).name, src, "text/x-python"))
    return out


METADATA_DEPTH = 16  # the resolved experiment nests 6 deep (world.ros2.robots.<id>.offset)


def metadata_doc(meta: dict[str, str]) -> dict:
    """The fleet.config record's JSON, through the wire's bounded loader (a file is untrusted
    input: MessageError or ConfigError, never another exception)."""
    from fleet.wire.messages import loads_bounded

    doc = loads_bounded(meta["json"].encode(), "fleet.config metadata", max_depth=METADATA_DEPTH)
    if not isinstance(doc, dict) or not isinstance(doc.get("experiment"), dict):
        raise ConfigError("fleet.config metadata: no experiment object")
    return doc


def experiment_from_metadata(meta: dict[str, str], doc: dict | None = None) -> Experiment:
    """Inverse of config_metadata (the resolved experiment); doc: metadata_doc(meta), if read already."""
    return parse_experiment((doc or metadata_doc(meta))["experiment"], "fleet.config metadata")
