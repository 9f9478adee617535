"""Names and texts that reach code: model variables, problem names, C prefixes, units.

A name is letters, digits and underscores starting with a letter, and not a
Python or C keyword, so that it can be a Python keyword argument, part of a C
identifier and a file name (never a path), and never needs quoting.

A C prefix (``mpcgen generate --prefix``, or the problem's name in lowercase
when none is given) names the generated files ``include/PREFIX.h``,
``src/PREFIX.c``, ... and starts every public C identifier: lowercase
letters, digits and underscores starting with a letter, at most
:data:`MAX_PREFIX` characters, not a keyword, and never :data:`RESERVED_PREFIX`
or ``RESERVED_PREFIX_...``, the names of the fixed solver sources that sit
beside them (``src/mpcgen_qp.c``, ``src/mpcgen_qp_config.h``,
``src/mpcgen_box.c``) and of their symbols; :func:`prefix_problem` is that rule,
used by ``mpcgen check`` and ``mpcgen generate`` alike.

A free text that reaches a C comment (a description, a unit, a variable's
documentation) is one line of printable characters without ``/*`` or ``*/``,
at most :data:`MAX_TEXT` characters; the C emitter escapes comments as well.
"""

import keyword
import re

from .errors import ModelError

__all__ = ["NAME_RE", "C_KEYWORDS", "check_identifier", "text_problem", "check_text", "prefix_problem",
           "RESERVED_PREFIX", "MAX_PREFIX"]

NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: The longest name (a C identifier part and a file name) and the longest free text.
MAX_NAME = 64
MAX_TEXT = 500
#: The longest C prefix (C99 guarantees 31 significant characters of an external identifier).
MAX_PREFIX = 31
#: The prefix of the fixed solver sources copied into every QP controller's folder (``src/mpcgen_qp.c``,
#: ``mpcgen_qp.h``, ``mpcgen_qp_config.h``, ``mpcgen_box.c``, ``mpcgen_box.h``) and of their symbols and
#: macros: a controller prefix ``mpcgen`` or ``mpcgen_...`` would overwrite them or collide with them.
RESERVED_PREFIX = "mpcgen"
_PREFIX_RE = re.compile(r"^[a-z][a-z0-9_]*$")
C_KEYWORDS = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double",
    "else", "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long",
    "register", "restrict", "return", "short", "signed", "sizeof", "static", "struct",
    "switch", "typedef", "union", "unsigned", "void", "volatile", "while", "_Bool",
    "_Complex", "_Imaginary",
}


def check_identifier(name, what):
    """Check that ``name`` can be used as a Python and C identifier.

    Parameters
    ----------
    name : str
        The name to check.
    what : str
        What the name is for, used in the error message.

    Raises
    ------
    ModelError
        If the name is not a string of letters, digits and underscores starting
        with a letter, or if it is a Python or C keyword.
    """
    if not isinstance(name, str) or not NAME_RE.match(name) or len(name) > MAX_NAME:
        raise ModelError(
            f"{what} name {name!r} is not valid: expected letters, digits and "
            f"underscores, starting with a letter, at most {MAX_NAME} characters"
        )
    if keyword.iskeyword(name) or name in C_KEYWORDS:
        raise ModelError(f"{what} name {name!r} is a Python or C keyword")
    return name


def text_problem(text, limit=MAX_TEXT):
    """What is wrong with a free text that reaches generated files, or ``None``.

    Parameters
    ----------
    text : str
    limit : int, optional
        The longest accepted text.
    """
    if not isinstance(text, str):
        return f"expected a text, got {type(text).__name__}"
    if len(text) > limit:
        return f"longer than {limit} characters ({len(text)})"
    for i, ch in enumerate(text):
        if not ch.isprintable():
            return f"character {i + 1} is the control character {ch!r}; expected one line of printable text"
    for bad in ("/*", "*/"):
        if bad in text:
            return f"contains {bad!r}, which would end or open a C comment"
    return None


def check_text(text, what, limit=MAX_TEXT):
    """Check a free text (:func:`text_problem`); raise :class:`ModelError` naming ``what``."""
    problem = text_problem(text, limit)
    if problem is not None:
        raise ModelError(f"{what} {text!r}: {problem}")
    return text


def prefix_problem(prefix):
    """What is wrong with a C prefix, or ``None`` (the rule of the module docstring).

    Parameters
    ----------
    prefix : str
        The prefix (``--prefix``, or a problem's name in lowercase).

    Returns
    -------
    str or None
        The reason, one line starting with "is" (to follow the prefix), or ``None`` when it is valid.
    """
    if not isinstance(prefix, str) or not _PREFIX_RE.match(prefix):
        return ("is not valid: expected lowercase letters, digits and underscores, starting with a letter, "
                f"at most {MAX_PREFIX} characters")
    if len(prefix) > MAX_PREFIX:
        return f"is not valid: {len(prefix)} characters, more than the {MAX_PREFIX} of a C prefix"
    if prefix in C_KEYWORDS or keyword.iskeyword(prefix):
        return "is a C or Python keyword"
    if prefix == RESERVED_PREFIX or prefix.startswith(RESERVED_PREFIX + "_"):
        return (f"is reserved: {RESERVED_PREFIX!r} and {RESERVED_PREFIX + '_...'!r} name the QP solver's own files "
                "and symbols (src/mpcgen_qp.c, src/mpcgen_box.c), which the controller's would overwrite")
    return None
