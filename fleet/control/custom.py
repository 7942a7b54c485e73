"""A researcher's own control law: found, imported, checked and called (docs/laws.md).

A custom law is a Python callable ``function(m, **params)``. ``m`` (``Measurements``) holds
what a robot's camera gives, with the neighbours on the last axis: one robot's (k,) arrays in
its agent, every robot's (n, n) in fleet sim, (B, n, n) for a batch of a sweep. It returns
omega, or a pair (v, omega), over the leading axes: () for one robot, (n,) or (B, n).

The same module serves every process: the experiment records its source file and sha256
(``law.file``, ``law.sha256``), and whoever imports it (an agent, the fork server, a Dask
worker, a replay) checks that the bytes it runs are those. Nothing here opens a session.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.machinery
import importlib.util
import inspect
import sys
import traceback
import types
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from fleet.errors import ConfigError


class Measurements(NamedTuple):
    """What one robot (or every robot) measures at a tick; neighbours on the last axis.

    bearing: beta_ij [rad], from the heading to the ray to j, counter-clockwise, in [-pi, pi)
    (eq. 9); range: l_ij [m]; flow: d beta_ij / dt [rad/s] (eq. 10, includes -omega_i); loom:
    1/tau_ij = (dl_ij/dt) / l_ij [1/s] (eq. 11); flow and loom NaN unless ``law.rates``.
    weights: 1 for a neighbour now, 0 otherwise: an entry of weight 0 is not a measurement
    (it may hold anything, NaN too) and is never to be read. speed: the robot's configured
    speed v [m/s]; omega_self: its own turn rate, the one it commanded last [rad/s]; t: the
    tick's time [s]. speed and omega_self have the leading shape; t is a float.
    """

    bearing: np.ndarray
    range: np.ndarray
    flow: np.ndarray
    loom: np.ndarray
    weights: np.ndarray
    speed: np.ndarray | float
    omega_self: np.ndarray | float
    t: float


class LawFault(Exception):
    """A law's call went wrong at run time; ``reason`` is the count it goes to."""

    def __init__(self, reason: str, detail: str):
        super().__init__(detail)
        self.reason = reason  # law_error | law_nonfinite


def sha256_of(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _split(function: str) -> tuple[str, str]:
    module, _, attr = function.partition(":")
    return module, attr


def locate(function: str, beside: Path | None) -> Path:
    """The source file of ``module`` in ``module:callable``: beside the experiment file first
    (``beside/pkg/mod.py`` or ``.../__init__.py``), then on sys.path. ConfigError if none."""
    module, _ = _split(function)
    parts = module.split(".")
    if beside is not None:
        base = Path(beside).joinpath(*parts)
        for cand in (base.with_suffix(".py"), base / "__init__.py"):
            if cand.is_file():
                return cand.resolve()
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError) as exc:  # a parent package that is not there, or raises
        spec = None
        why = f" ({type(exc).__name__}: {exc})"
    else:
        why = ""
    if spec is None or spec.origin is None:
        where = f"beside the experiment ({beside}) nor " if beside is not None else ""
        raise ConfigError(f"law.function: module {module!r} not found {where}on sys.path{why}")
    origin = Path(spec.origin)
    if origin.suffix != ".py":
        raise ConfigError(f"law.function: module {module!r} is {origin}, not a Python source file")
    return origin.resolve()


def _root(module: str, file: Path) -> Path:
    """The folder to put on sys.path for ``module`` to import from ``file``."""
    up = module.count(".") + (1 if file.name == "__init__.py" else 0)
    root = file.parent
    for _ in range(up):
        root = root.parent
    return root


_loaded: dict[tuple[str, str], types.ModuleType] = {}


def load_module(module: str, file: str | Path, sha256: str | None) -> types.ModuleType:
    """Import the law's module from ``file`` (its folder root on sys.path, so it may import its
    siblings), checking the bytes' sha256; where ``file`` is not on this host (a Dask worker,
    another machine) the module is imported by name from sys.path and checked the same way.
    ConfigError naming what is missing and what to do."""
    file = Path(file)
    key = (str(file), sha256 or "")
    if key in _loaded:
        return _loaded[key]
    if not file.is_file():
        # by name on this host's path (not sys.modules: a module of that name may be loaded already)
        spec = importlib.machinery.PathFinder.find_spec(module) if "." not in module else None
        if spec is None or spec.origin is None:
            raise ConfigError(f"law.function: {module} ({file}) is not on this host: copy {file.name} there, "
                              f"beside the experiment or on the Python path (sha256 {sha256})")
        file = Path(spec.origin)
    src = file.read_bytes()
    got = hashlib.sha256(src).hexdigest()
    if sha256 is not None and got != sha256:
        raise ConfigError(f"law.function: {file} is not the file the experiment recorded "
                          f"(sha256 {got[:12]}... against {sha256[:12]}...): the same law must run everywhere")
    root = str(_root(module, file))
    if root not in sys.path:
        sys.path.append(root)  # its own siblings; after everything else, so it shadows nothing
    if "." in module:  # a package's module: imported as one (its parents run, relative imports work)
        for name in [m for m in sys.modules if m == module or m.startswith(module.split(".")[0] + ".")]:
            if getattr(sys.modules[name], "__file__", None) not in (None, str(file)):
                del sys.modules[name]
        mod = importlib.import_module(module)
        if Path(mod.__file__).resolve() != file.resolve():
            raise ConfigError(f"law.function: {module} imports from {mod.__file__}, not {file}")
    else:  # the very bytes hashed, compiled under the file's name (tracebacks show its lines)
        mod = importlib.util.module_from_spec(importlib.util.spec_from_file_location(module, file))
        previous = sys.modules.get(module)
        sys.modules[module] = mod
        try:
            exec(compile(src, str(file), "exec"), mod.__dict__)  # noqa: S102 - the experiment's own law
        except BaseException:
            if previous is None:
                sys.modules.pop(module, None)
            else:
                sys.modules[module] = previous
            raise
    _loaded[key] = mod
    return mod


def load(law) -> Callable:
    """The callable of a resolved custom ``Law`` (fleet.config): ConfigError if it cannot be had."""
    module, attr = _split(law.function)
    if law.file is None:
        raise ConfigError("law.file: the custom law was never located (load the experiment from its file)")
    try:
        mod = load_module(module, law.file, law.sha256)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's module raised while importing: say so, one line
        raise ConfigError(f"law.function: importing {module} ({law.file}) raised {_one_line(exc)}") from None
    fn = getattr(mod, attr, None)
    if fn is None:
        names = [n for n in vars(mod) if callable(vars(mod)[n]) and not n.startswith("_")]
        near = difflib.get_close_matches(attr, names, n=1, cutoff=0.6)
        raise ConfigError(f"law.function: {module} ({law.file}) has no {attr!r}"
                          + (f" (did you mean {near[0]!r}?)" if near else ""))
    if not callable(fn):
        raise ConfigError(f"law.function: {law.function} is a {type(fn).__name__}, not a callable")
    return fn


def check_params(fn: Callable, law) -> None:
    """law.params against the callable's signature: what it does not take, and what it lacks."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):  # a builtin without one: nothing to check
        return
    ps = list(sig.parameters.values())
    if not ps or ps[0].kind not in (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                    inspect.Parameter.VAR_POSITIONAL):
        raise ConfigError(f"law.function: {law.function} must take the measurements as its first argument: "
                          f"def {_split(law.function)[1]}(m, ...)")
    rest = ps[1:] if ps[0].kind != inspect.Parameter.VAR_POSITIONAL else ps
    takes_any = any(p.kind == inspect.Parameter.VAR_KEYWORD for p in rest)
    names = [p.name for p in rest if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                                  inspect.Parameter.KEYWORD_ONLY)]
    for key in law.params:
        if key not in names and not takes_any:
            near = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
            raise ConfigError(f"law.params.{key}: {law.function} takes no parameter {key!r}"
                              + (f" (did you mean {near[0]!r}?)" if near else f" (it takes {', '.join(names) or 'none'})"))
    for p in rest:
        if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY) \
                and p.default is inspect.Parameter.empty and p.name not in law.params:
            raise ConfigError(f"law.params: {law.function} needs {p.name!r} (give law.params.{p.name})")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:200]}" if text else type(exc).__name__


def call(fn: Callable, m: Measurements, params: dict, lead: tuple,
         per_robot: bool = False) -> tuple[np.ndarray | None, np.ndarray]:
    """(v or None, omega) of the law at m, each of shape ``lead`` (float64); LawFault if it
    raises (law_error), returns what is not a number or pair of numbers of that shape
    (law_error), or anything not finite (law_nonfinite; ``per_robot``: returned as it is, for
    the caller to stop just those robots)."""
    try:
        out = fn(m, **params)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's code: its fault, counted (an exit too)
        global _last_tb
        _last_tb = "".join(traceback.format_exception(exc))
        raise LawFault("law_error", f"raised {_one_line(exc)}") from exc
    v = None
    if isinstance(out, tuple):
        if len(out) != 2:
            raise LawFault("law_error", f"returned a tuple of {len(out)}: give omega, or (v, omega)")
        v, out = out
    v = None if v is None else _as_lead(v, lead, "v")
    omega = _as_lead(out, lead, "omega")
    for name, arr in (("v", v), ("omega", omega)):
        if arr is not None and not per_robot and not np.all(np.isfinite(arr)):
            raise LawFault("law_nonfinite", f"returned {name} not finite ({_first_bad(arr)})")
    return v, omega


_last_tb = ""


def last_traceback() -> str:
    """The traceback of the newest exception a law raised in this process ("" if none)."""
    return _last_tb


def _as_lead(value, lead: tuple, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise LawFault("law_error", f"returned {what} {type(value).__name__}, not a number") from None
    if arr.shape == lead:
        return arr
    if arr.shape == ():
        return np.broadcast_to(arr, lead)
    shape = "a number" if lead == () else f"shape {lead}"
    raise LawFault("law_error", f"returned {what} of shape {arr.shape}, expected {shape} (one per robot)")


def _first_bad(arr: np.ndarray) -> str:
    flat = np.ravel(arr)
    k = int(np.flatnonzero(~np.isfinite(flat))[0])
    where = tuple(int(i) for i in np.unravel_index(k, arr.shape))
    return f"{flat[k]}" if arr.ndim == 0 else f"{flat[k]} at index {where[0] if len(where) == 1 else where}"


def agent_measurements(meas, speed: float, omega_self: float, t: float) -> Measurements:
    """One robot's (k,) arrays from its estimator's measurements (rid, range, bearing, flow,
    loom), every listed neighbour with weight 1."""
    if meas:
        _, rng, beta, flow, loom = zip(*meas)
        rng, beta, flow, loom = (np.array(c, float) for c in (rng, beta, flow, loom))
    else:
        rng = beta = flow = loom = np.zeros(0)
    return Measurements(beta, rng, flow, loom, np.ones(len(meas)), float(speed), float(omega_self), float(t))


def probe(fn: Callable, law, ids, xy, theta, adjacency, speed: float) -> None:
    """Call the law once as fleet sim will ((n, n) at the initial poses) and once per robot as
    its agent will ((k,) arrays; flow and loom NaN, as before any track is fitted): ConfigError
    naming the robot on a raise, a wrong shape or a value not finite."""
    from fleet.control.measurements import all_pairs

    xy = np.asarray(xy, float)
    theta = np.asarray(theta, float)
    n = len(ids)
    vis = all_pairs(xy, theta, speed, 0.0, rates=law.rates)
    nan = np.full((n, n), np.nan)
    every = Measurements(vis.bearing, vis.range, nan if vis.flow is None else vis.flow,
                         nan if vis.loom is None else vis.loom, np.asarray(adjacency, float),
                         np.full(n, float(speed)), np.zeros(n), 0.0)
    try:
        call(fn, every, law.params, (n,))
    except LawFault as exc:
        raise ConfigError(f"law.function: {law.function} {exc} when called for all {n} robots at once "
                          f"(fleet sim's (n, n) arrays) on the first measurements") from None
    for i, rid in enumerate(ids):
        k = np.flatnonzero(np.asarray(adjacency)[i])
        one = Measurements(vis.bearing[i, k], vis.range[i, k], np.full(len(k), np.nan), np.full(len(k), np.nan),
                           np.ones(len(k)), float(speed), 0.0, 0.0)
        try:
            call(fn, one, law.params, ())
        except LawFault as exc:
            raise ConfigError(f"law.function: {law.function} {exc} for robot {rid} (its agent's ({len(k)},) arrays) "
                              f"on the first measurements") from None
