"""The control law: one of the paper's by name, or a custom callable (docs/laws.md), and
the avoidance term (22)."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Field, model_validator

from fleet.config.base import Strict
from fleet.control import lawbook


LAWS = tuple(lawbook.BUILT_IN)  # the paper's laws, by the names of fleet.control.lawbook's table
# laws that need what no robot measures (neighbour headings, shape variables): fleet sim only
SIM_ONLY_LAWS = {name: spec.sim_only for name, spec in lawbook.BUILT_IN.items() if spec.sim_only}


def _law_param(v):
    """A custom law's keyword argument: a finite number, a bool, a string or a list of numbers."""
    def number(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)

    if isinstance(v, (bool, str)) or number(v) or (isinstance(v, list) and len(v) <= 10_000 and all(map(number, v))):
        return v
    raise ValueError("a law parameter is a finite number, a bool, a string or a list of numbers "
                     f"(got {type(v).__name__})")


LawParam = Annotated[Any, AfterValidator(_law_param)]
FUNCTION_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*$"


class Law(Strict):
    name: Literal[LAWS + ("custom",)] = Field(
        description="control law, by paper equation (docs/design.md), or custom: a Python callable of your own "
                    "(law.function; docs/laws.md)")
    kappa: float | None = Field(None, description="formation gain of a built-in law: < 0 for parallel laws "
                                                  "(4)(12)(18), > 0 for circular (6)(19); a custom law takes its "
                                                  "gains in params")
    omega0: float = Field(0.0, description="circling rate omega0 [rad/s] of (6)/(19); radius = speed/omega0")
    form: Literal["no-division", "printed"] = Field(
        "no-division", description="law (18): 'printed' divides as in the paper; 'no-division' solves (17) with own turn rate"
    )
    singular_eps: float = Field(1e-3, gt=0.0, description="law (18) printed: |denominator| below this is singular")
    function: str | None = Field(None, max_length=200, pattern=FUNCTION_PATTERN,
                                 description="custom: module:callable; the module is looked up beside the "
                                             "experiment file, then on sys.path")
    params: dict[str, LawParam] = Field(default_factory=dict, max_length=64,
                                        description="custom: keyword arguments of the callable, checked against "
                                                    "its signature before anything starts")
    rates: bool = Field(False, description="custom: true: the estimator supplies optical flow and loom (a track "
                                           "fit per neighbour); false: they are NaN")
    file: str | None = Field(None, max_length=4096,
                             description="custom: the module's source file, absolute; fleet finds it and sets it "
                                         "(the recording carries the file itself)")
    sha256: str | None = Field(None, pattern=r"^[0-9a-f]{64}$",
                               description="custom: the source file's sha256; fleet sets it, and every process "
                                           "that imports the law checks it")

    @model_validator(mode="after")
    def _signs(self):
        if self.name == "custom":
            return self._custom()
        for what in ("function", "file", "sha256"):
            if getattr(self, what) is not None:
                raise ValueError(f"law.{what} is for name: custom (law {self.name} is built in)")
        if self.params or self.rates:
            raise ValueError(f"law.{'params' if self.params else 'rates'} is for name: custom "
                             f"(law {self.name} is built in)")
        if self.kappa is None:
            raise ValueError(f"law {self.name} needs kappa")
        family = lawbook.spec(self.name).family
        if family == "parallel" and not self.kappa < 0:
            raise ValueError(f"kappa must be < 0 for {self.name} (got {self.kappa})")
        if family == "circular":
            if self.omega0 == 0:
                raise ValueError(f"omega0 must be non-zero for {self.name}")
            # the balanced circle is stable for kappa * omega0 > 0 (Sec. III-B): a clockwise
            # circle (omega0 < 0) needs kappa < 0; the opposite sign drives the centres apart
            if not self.kappa * self.omega0 > 0:
                want = "> 0" if self.omega0 > 0 else "< 0"
                raise ValueError(f"kappa must have the sign of omega0 ({want} for omega0 = {self.omega0:g}) "
                                 f"for {self.name} (got {self.kappa:g})")
        return self

    def _custom(self):
        if self.function is None:
            raise ValueError("law name: custom needs law.function (module:callable, e.g. pursuit:omega)")
        if self.kappa is not None or self.omega0 != 0:
            raise ValueError(f"law.{'kappa' if self.kappa is not None else 'omega0'} is a built-in law's gain; "
                             f"a custom law takes its own in law.params")
        for key in self.params:
            if not key.isidentifier() or key == "m":
                raise ValueError(f"law.params: {key!r} is not a keyword argument name")
        return self

    @property
    def circling(self) -> bool:
        """A built-in circular law (6), (19): its circle has radius speed / |omega0|."""
        return lawbook.spec(self.name).family == "circular"

    @property
    def wants_rates(self) -> bool:
        """Does the law read optical flow and loom (the estimator then fits a track per neighbour)?"""
        return lawbook.spec(self.name).rates or (self.name == "custom" and self.rates)

    @property
    def label(self) -> str:
        """The law as a console line names it."""
        return f"custom {self.function}" if self.name == "custom" else self.name


class Avoidance(Strict):
    enabled: bool = Field(False, description="add the spacing term (22) to the law, giving (23)/(24)")
    kappa_p: float = Field(0.05, gt=0.0, description="spacing gain kappa_p > 0 of (22)")
    d0: float = Field(0.5, gt=0.0, description="desired neighbour distance d0 [m] of f = d0/l + log l (21)")
