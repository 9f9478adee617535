"""Comparing committed text output with a fresh one: the words exactly, the numbers to a tolerance.

Generated C, READMEs and reports hold numbers computed with LAPACK/BLAS, whose last
bits depend on the CPU kernel OpenBLAS picks (the same design on an Intel and on an
AMD machine differs in the 16th digit).  A committed file is current when every
non-number character is the same and every number agrees to ``rtol`` (relative to
the larger of the two) or ``atol``.
"""

import re

_NUMBER = re.compile(r"(?<![A-Za-z_0-9.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def _split(text):
    return _NUMBER.split(text), _NUMBER.findall(text)


def differences(a, b, rtol=1e-9, atol=1e-12):
    """The first difference between two texts, or None when they agree (see the module)."""
    words_a, nums_a = _split(a)
    words_b, nums_b = _split(b)
    if words_a != words_b or len(nums_a) != len(nums_b):
        for i, (x, y) in enumerate(zip(words_a, words_b)):
            if x != y:
                return f"text differs near {x[:60]!r} / {y[:60]!r}"
        return "different number of words or numbers"
    for x, y in zip(nums_a, nums_b):
        if x == y:
            continue
        is_int = not any(c in x + y for c in ".eE")
        fx, fy = float(x), float(y)
        if is_int or abs(fx - fy) > max(atol, rtol * max(abs(fx), abs(fy))):
            return f"number {x} against {y}"
    return None


def generated_file_differences(rel, a, b, begin, end):
    """:func:`differences` of a generated folder's file ``rel`` (texts ``a``, ``b``), leaving out what the
    generating machine measured: the README's block between ``begin`` and ``end`` and a certificate's
    measured costs (``certificate.wcet`` of ``NAME.json``)."""
    import json

    if rel.name == "README.md":
        a, b = (re.sub(f"{begin}.*?{end}", "", t, flags=re.S) for t in (a, b))
    if rel.suffix == ".json" and '"certificate"' in a:
        a, b = (json.dumps({**json.loads(t), "certificate": {**json.loads(t)["certificate"], "wcet": None}},
                           indent=1, sort_keys=True) for t in (a, b))
    return differences(a, b)
