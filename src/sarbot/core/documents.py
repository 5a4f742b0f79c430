"""Reading the documents users write (scenarios, configs): one mechanism at the edge.

- YAML is read with a loader that refuses duplicated keys (the last one would silently win) and names the line;
  files larger than :data:`MAX_DOCUMENT_BYTES` and nesting deeper than :data:`MAX_DEPTH` are refused before they
  can hang or exhaust the interpreter.
- Validation is strict (:func:`validate_strict`): the decoded document goes through pydantic's JSON mode with
  ``strict=True``, so ``"16"`` is not an int, ``true`` not a number, ``"yes"`` not a bool, while YAML lists still
  fill tuples; and every float must be finite (the models say ``allow_inf_nan=False``). Code that builds models
  itself keeps pydantic's ordinary (lax) mode.
- :func:`format_errors` turns a ValidationError into ``FILE: field.path: reason`` parts.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

MAX_DOCUMENT_BYTES = 4 * 1024 * 1024  # far beyond any building a robot explores; a 52 MB file is a mistake
MAX_DEPTH = 32  # the config tree is 4 deep; scenarios 3

M = TypeVar("M", bound=BaseModel)


class DocumentError(ValueError):
    """A document that cannot be read: the message names the file (and line or field)."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a mapping with the same key twice."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            continue  # the base constructor reports unhashable keys itself
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicated key {key!r} (first on line {seen[key] + 1})", key_node.start_mark
            )
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.2's booleans only: true / false. YAML 1.1's yes / no / on / off stay strings, which a bool field refuses
# (a "yes" that silently became True is what strict reading is for).
_UniqueKeyLoader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)


def _depth(obj: Any, limit: int) -> int:
    """Nesting depth of lists and dicts, counted without recursion (stops past ``limit``)."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, dict | list):
            deepest = max(deepest, d)
            if deepest > limit:
                return deepest
            stack.extend((v, d + 1) for v in (o.values() if isinstance(o, dict) else o))
    return deepest


def parse_yaml(text: str, source: str) -> Any:
    """Decode YAML text; errors name ``source`` and the line."""
    if len(text.encode("utf-8", errors="replace")) > MAX_DOCUMENT_BYTES:
        raise DocumentError(
            f"{source}: larger than {MAX_DOCUMENT_BYTES // (1024 * 1024)} MB: not a document sarbot reads"
        )
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise DocumentError(f"{source}: {where}not valid YAML: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise DocumentError(f"{source}: not valid YAML: {exc}".replace("\n", " ")) from None
    except RecursionError:
        raise DocumentError(f"{source}: nested too deeply (more than {MAX_DEPTH} levels)") from None
    if _depth(data, MAX_DEPTH) > MAX_DEPTH:
        raise DocumentError(f"{source}: nested too deeply (more than {MAX_DEPTH} levels)")
    return data


def read_yaml(path: Path) -> Any:
    """Read and decode a YAML file (see :func:`parse_yaml`); a file that cannot be read names itself."""
    try:
        size = path.stat().st_size
        if size > MAX_DOCUMENT_BYTES:
            raise DocumentError(f"{path}: {size / 1e6:.0f} MB is larger than any document sarbot reads")
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise DocumentError(f"{path}: cannot read: {exc}") from None
    return parse_yaml(text, str(path))


def validate_strict(model: type[M], data: Any) -> M:
    """``model`` from a decoded document, strictly (see the module docstring); raises ValidationError."""
    try:
        text = json.dumps(data, default=str, allow_nan=True)  # NaN and inf travel, and the model refuses them
    except (TypeError, ValueError, RecursionError) as exc:
        raise DocumentError(f"cannot read the document's values: {exc}") from None
    return model.model_validate_json(text, strict=True)


def field_path(loc: tuple[int | str, ...]) -> str:
    """A validation error's location as ``walls.0.start``; a key that is empty or holds line breaks or other
    unprintable characters is quoted (``walls.0.'\\n'``), so that an error stays one line."""
    parts = []
    for x in loc:
        text = str(x)
        parts.append(text if text and text.isprintable() and text.strip() == text else repr(text))
    return ".".join(parts)


def one_line(text: str) -> str:
    """Line breaks and other unprintable characters escaped: an error message is one line."""
    return text if text.isprintable() else "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def format_errors(source: str, exc: ValidationError) -> list[str]:
    """``source: field.path: reason`` for each error (an unknown key says so)."""
    out = []
    for e in exc.errors():
        loc = field_path(e["loc"])
        msg = "unknown key" if e["type"] == "extra_forbidden" else one_line(e["msg"])
        out.append(f"{source}: {loc or '<root>'}: {msg}")
    return out
