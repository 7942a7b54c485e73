"""Write the docs site's configuration reference from the pydantic models' field descriptions
(run by mkdocs-gen-files at every build, so the reference cannot drift from the code)."""

from __future__ import annotations

import sys
import typing

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from fleet.config import Experiment

SECTIONS = []  # (dotted path, model), depth first, each model once per path


def _models_in(tp) -> list[type[BaseModel]]:
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [tp]
    return [m for a in typing.get_args(tp) for m in _models_in(a)]


def _type_name(tp) -> str:
    text = str(tp).replace("typing.", "").replace("NoneType", "None")
    if isinstance(tp, type) and not typing.get_args(tp):
        text = tp.__name__
    for m in ("fleet.config.", "annotated_types."):
        text = text.replace(m, "")
    return text.replace("|", "\\|")


def _default(field) -> str:
    if field.default_factory is not None:
        value = field.default_factory()
    elif field.default is PydanticUndefined:
        return "**required**"
    else:
        value = field.default
    if isinstance(value, BaseModel):
        return "(section below)"
    return f"`{value!r}`".replace("|", "\\|")


def walk(path: str, model: type[BaseModel]) -> None:
    SECTIONS.append((path, model))
    for name, field in model.model_fields.items():
        for sub in _models_in(field.annotation):
            walk(f"{path}.{name}" if path else name, sub)


def page() -> str:
    walk("", Experiment)
    out = ["# Configuration reference", "",
           "Every key of an experiment file, from the models' own descriptions (`fleet/config/`); this page is "
           "generated at each build of the docs. Unknown keys are refused everywhere, and no value is coerced "
           "(a string is not a number). How to write one: [Writing an experiment](../guides/experiments.md).", ""]
    for path, model in SECTIONS:
        out += [f"## `{path or 'experiment'}`", ""]
        doc = (model.__doc__ or "").strip()
        if doc and not doc.startswith(("A base class", "Usage docs")):
            out += [" ".join(doc.split()), ""]
        out += ["| key | type | default | meaning |", "|---|---|---|---|"]
        for name, field in model.model_fields.items():
            desc = " ".join((field.description or "").split()).replace("|", "\\|").replace("[", "\\[")
            out.append(f"| `{name}` | {_type_name(field.annotation)} | {_default(field)} | {desc} |")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__" and "mkdocs" not in sys.modules:  # by hand: print it
    print(page())
else:  # in the docs build (mkdocs-gen-files)
    import mkdocs_gen_files

    with mkdocs_gen_files.open("reference/config.md", "w") as f:
        f.write(page())
