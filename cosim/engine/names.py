"""What an FMU names is data, never a path or markup: the modelIdentifier
must be a plain C identifier before it names a binary, a declared source
file a plain relative path inside sources/, and any text the FMU controls
(names, descriptions, messages, its log) is shown escaped."""

import re

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# one component of a declared source file's path: no "..", no separators, no controls
_COMPONENT = re.compile(r"[A-Za-z0-9_+\-][A-Za-z0-9_.+\-]*")


class UnsafeName(ValueError):
    """An FMU-controlled name that cannot safely become a path."""


def identifier(name):
    """``name`` if it is a plain C identifier (FMI 2.0 §2.2.1: the
    modelIdentifier names the binary and prefixes its functions), else
    UnsafeName: it is never joined to a path."""
    if not isinstance(name, str) or not IDENTIFIER.fullmatch(name):
        raise UnsafeName(f"the modelIdentifier {printable(repr(name))} is not a plain C "
                         "identifier: it names no file")
    return name


def source_file(name):
    """``name`` if it is a relative path of plain components (FMI 2.0 §2.4:
    relative to sources/, '/' as separator), else UnsafeName."""
    parts = name.split("/") if isinstance(name, str) else [None]
    if not all(isinstance(p, str) and _COMPONENT.fullmatch(p) for p in parts):
        raise UnsafeName(f"the declared source file {printable(repr(name))} is not a plain "
                         "relative path inside sources/")
    return name


def printable(text):
    """``text`` with every control character (and backslash) escaped, so it
    cannot move a terminal's cursor or split a row: one line, shown as is."""
    return "".join(ch if ch.isprintable() and ch != "\\" else
                   "\\\\" if ch == "\\" else ch.encode("unicode_escape").decode()
                   for ch in text)
