"""TOML files validated by pydantic schemas, with one-line errors in the file's own terms.

:class:`StrictModel` is the base of every file schema (problem, study):
frozen, unknown keys refused, and no boolean where the schema asks for a
number (``N = true`` is not N = 1).  :func:`read_toml_file` reads and
validates a file; :func:`format_validation_error` turns a pydantic error into
``FILE: key.path: what was expected; got VALUE``, with the union members'
names pydantic inserts into its locations left out.
"""

from __future__ import annotations

import difflib
import re
import tomllib
from pathlib import Path

from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationError, model_validator
from pydantic_core import PydanticCustomError

from ..errors import ModelError
from ..names import MAX_NAME, check_identifier, text_problem

__all__ = ["StrictModel", "Name", "Text", "format_validation_error", "read_toml_file", "read_toml_data"]


def _name(value):
    try:
        return check_identifier(value, "the")
    except ModelError:
        raise ValueError(f"not a name: expected letters, digits and underscores starting with a letter, at most "
                         f"{MAX_NAME} characters, not a C or Python keyword (a name is a file name and part of "
                         "C identifiers, never a path)") from None


def _text(value):
    problem = text_problem(value)
    if problem is not None:
        raise ValueError(problem)
    return value


#: A name that becomes a folder, a file and part of C identifiers (:func:`mpcgen.names.check_identifier`).
Name = Annotated[str, AfterValidator(_name)]
#: One line of free text that may reach generated comments (:func:`mpcgen.names.text_problem`).
Text = Annotated[str, AfterValidator(_text)]


def _admits(annotation, kind):
    """Whether a type annotation admits values of ``kind`` (bool) or pydantic models anywhere inside."""
    if annotation is kind or (isinstance(annotation, type) and issubclass(annotation, BaseModel) and kind is BaseModel):
        return True
    return any(_admits(a, kind) for a in getattr(annotation, "__args__", ()) if a is not type(None))


def _toml_text(value):
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_text(v) for v in value) + "]"
    return repr(value)


def _holds_bool(value):
    if isinstance(value, bool):
        return True
    if isinstance(value, (list, tuple)):
        return any(_holds_bool(v) for v in value)
    if isinstance(value, dict):
        return any(_holds_bool(v) for v in value.values())
    return False


class StrictModel(BaseModel):
    """A frozen schema that forbids unknown keys and booleans where a number is expected."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _no_booleans_as_numbers(cls, data):
        """``N = true`` is not N = 1: a boolean only where the schema asks for one."""
        if isinstance(data, dict):
            for name, value in data.items():
                fld = cls.model_fields.get(name)
                if fld is None or not _holds_bool(value):
                    continue
                if not _admits(fld.annotation, bool) and not _admits(fld.annotation, BaseModel):
                    raise PydanticCustomError(
                        "boolean_not_number", "expected a number, got {value} (a boolean)",
                        {"field": name, "value": _toml_text(value)})
        return data


_TYPE_NAMES = frozenset({"float", "int", "str", "bool", "list", "dict", "tuple", "none"})


def _is_key_name(part):
    return str(part).isidentifier() and str(part) not in _TYPE_NAMES


def _key_path(loc, data=None, tagged=()):
    """The key path of a pydantic error location in the file's own terms.

    pydantic inserts the names of union members (``constrained-float``,
    ``list[...]``, ``float``) and the controller's discriminator tag into the
    location; walking the data keeps only the keys and indices the file has.
    """
    out = ""
    node = data
    tracking = data is not None
    for k, part in enumerate(loc):
        if isinstance(part, int):
            if not tracking or isinstance(node, list):
                out += f"[{part}]"
                node = node[part] if isinstance(node, list) and part < len(node) else None
            continue
        if part in tagged and isinstance(node, dict) and node.get("type") == part:
            continue  # pydantic's discriminator tag is not a key of the file
        if tracking:
            if isinstance(node, dict) and part in node:
                node = node[part]
            elif isinstance(node, dict) and any(isinstance(nxt, str) and nxt in node for nxt in loc[k + 1:k + 2]):
                continue                                # a table the schema collects keys into (certify.ranges)
            elif isinstance(node, dict) and _is_key_name(part):
                node, tracking = None, False            # a missing key: nothing below it in the file
            else:
                continue                                # a union member's name
        elif not _is_key_name(part):
            continue                                    # a union member's name below a missing key
        out += ("." if out else "") + str(part)
    return out or "(top level)"


def _known_keys(loc, root, tagged=()):
    """The allowed keys at the parent of ``loc`` (for 'did you mean')."""
    model = root
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        fld = getattr(model, "model_fields", {}).get(part)
        if fld is None:
            model = tagged.get(part, model) if tagged else model
            continue
        ann = fld.annotation
        found = None
        for t in getattr(ann, "__args__", ()) + (ann,):
            if isinstance(t, type) and issubclass(t, BaseModel):
                found = t
        if found is None:
            return []
        model = found
    return list(getattr(model, "model_fields", {}))


def format_validation_error(path, err, data, root, tagged=None):
    """One line for a pydantic error: the file, the key path, what was expected and what was found."""
    loc = err["loc"]
    key = _key_path(loc, data, tagged or {})
    typ = err["type"]
    if typ == "extra_forbidden":
        known = _known_keys(loc, root, tagged or {})
        hint = difflib.get_close_matches(str(loc[-1]), known, n=1)
        msg = f"unknown key; expected one of {', '.join(known)}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
    elif typ == "missing":
        msg = "required key is missing"
    elif typ == "boolean_not_number":
        key = (f"{key}." if key != "(top level)" else "") + err["ctx"]["field"]
        msg = err["msg"]
    else:
        msg = err["msg"].removeprefix("Value error, ")
        msg = re.sub(r" or instance of \w+", "", msg)       # the schema's class names are not the file's terms
        if "input" in err and not isinstance(err["input"], dict):
            msg += f"; got {err['input']!r}"
    return f"{path}: {key}: {_plain(msg)}"


def _plain(msg):
    """A message without pydantic's internals: one line, no ``[type=...]``, no errors.pydantic.dev address, no
    "N validation error(s) for Model" header (a nested validation's text)."""
    msg = re.sub(r"\s*For further information visit https?://errors\.pydantic\.dev\S*", "", str(msg))
    msg = re.sub(r"\s*\[type=[^\]]*\]", "", msg)
    msg = re.sub(r"\d+ validation errors? for \w+\s*", "", msg)
    return " ".join(part.strip() for part in msg.splitlines() if part.strip())


def read_toml_data(path, error_cls, what):
    """Read a TOML file into a dict, with one-line errors naming the file.

    Parameters
    ----------
    path : str or Path
    error_cls : type
        The exception to raise (:class:`~mpcgen.errors.ProblemError`, :class:`~mpcgen.errors.StudyError`).
    what : str
        What the file is (``problem``, ``study``), for the message.

    Returns
    -------
    dict

    Raises
    ------
    error_cls
        Missing file, not UTF-8, invalid TOML, or nested too deeply to be read (a RecursionError).
    """
    path = Path(path)
    if not path.is_file():
        raise error_cls(f"{path}: {what} file not found")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise error_cls(f"{path}: not a UTF-8 text file (byte {exc.start}: {exc.object[exc.start:exc.start + 1]!r})"
                        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise error_cls(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error_cls(f"{path}: nested too deeply to be read (tables or arrays inside one another beyond "
                        f"Python's recursion limit); a {what} file needs a few levels") from None


def read_toml_file(path, schema, error_cls, what, tagged=None):
    """Read a TOML file and validate it against a pydantic schema.

    Returns
    -------
    (model, dict)
        The validated object and the raw data.

    Raises
    ------
    error_cls
        Missing file, invalid TOML, nesting too deep to read, or the first schema violation (unknown
        keys first, with a "did you mean"), naming the file and the key path.
    """
    path = Path(path)
    data = read_toml_data(path, error_cls, what)
    try:
        return schema.model_validate(data), data
    except RecursionError:
        raise error_cls(f"{path}: nested too deeply to be validated; a {what} file needs a few levels") from None
    except ValidationError as exc:
        errs = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")  # typos first
        more = f" (and {len(errs) - 1} more)" if len(errs) > 1 else ""
        raise error_cls(format_validation_error(path, errs[0], data, schema, tagged) + more) from None
