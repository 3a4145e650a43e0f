"""Names that become one folder of a path (a dataset, a protocol, an import): one component of a
safe alphabet, so that no name can leave the root it is joined to (``../x``, ``/abs``, ``.``)."""
from __future__ import annotations

import re

from benchmark.errors import BenchmarkError

#: Letters, digits, ``_``, ``-`` and ``.``, starting with a letter or digit, at most 100 characters.
SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")
RULE = ("must be one folder name: letters, digits, '_', '-' or '.', starting with a letter or digit "
        "(at most 100 characters)")


def check_name(key: str, value: object) -> str:
    """``value`` as a folder name, or a one-line error naming ``key``, the value and the rule."""
    text = str(value)
    if not SAFE_NAME.fullmatch(text):
        raise BenchmarkError(f"{key}={text!r}: {RULE}")
    return text
