"""The one YAML loader of the package's input files (scenario files, sweep files).

PyYAML implements YAML 1.1, which reads ``3.0e8`` and ``1e9`` (no dot, or no sign in the
exponent) as strings; :class:`Loader` reads numbers as YAML 1.2 and JSON do, otherwise it is
``yaml.SafeLoader`` (no Python objects). :func:`load_yaml` reads a file with it and turns
every failure into one line naming the file (``scenario file 'x.yaml': not valid YAML at line
3``), raised as the caller's error class.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml


class Loader(yaml.SafeLoader):
    """yaml.SafeLoader with YAML 1.2 floats: ``1e9``, ``3.0e8``, ``-2E-3``, ``.inf``, ``.nan``."""


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?$|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$"
    ),
    list("-+0123456789."),
)


class YamlFileError(ValueError):
    """A YAML file that cannot be read or parsed (one line)."""


def load_yaml(path, what: str = "YAML file", error: type[ValueError] = YamlFileError):
    """The document in the YAML file ``path`` ({} for an empty file), read with :class:`Loader`.

    A file that cannot be read or is not valid YAML raises ``error`` with one line:
    ``<what> '<path>': cannot be read (<reason>)`` or ``<what> '<path>': not valid YAML at line N``.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise error(f"{what} {str(p)!r}: cannot be read ({e.strerror or e})") from None
    except UnicodeDecodeError:
        raise error(f"{what} {str(p)!r}: not valid YAML (not UTF-8 text)") from None
    try:
        data = yaml.load(text, Loader=Loader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise error(f"{what} {str(p)!r}: not valid YAML{where}") from None
    return data if data is not None else {}
