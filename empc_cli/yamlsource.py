"""Read a YAML problem source into plain data with a key-path → line table.

This module is the YAML side of :mod:`empc_cli.loader`:

* :func:`read_source` reads a problem file, enforcing the size limit
  (:data:`MAX_FILE_BYTES`) and UTF-8 decoding;
* :func:`compose_text` composes the YAML text with a safe loader that rejects
  anchors and aliases, duplicate keys and non-core tags, and turns the node
  tree into plain ``dict``/``list``/scalar data while recording the line of
  every key path in the returned error context (:class:`~empc_cli.schema._Ctx`).

Errors are raised as :class:`~empc_cli.errors.ProblemFileError`. Building a
:class:`~empc_cli.problem.Problem` from the data is left to the loader.
"""

from __future__ import annotations

import os
import re

import yaml

from .errors import ProblemFileError
from .schema import _Ctx, _render_path, _short

MAX_FILE_BYTES = 1_000_000
MAX_DEPTH = 64

#: The top-level keys that make a YAML file an empc problem (see :func:`looks_like_problem`).
PROBLEM_MARKER_KEYS = ("model", "horizon", "parameters")
_TOP_KEY_RE = re.compile(r"""^(?:"|')?([A-Za-z_]\w*)(?:"|')?[ \t]*:(?:[ \t]|$)""", re.M)


def read_source(file: str) -> tuple[bytes, str]:
    """Read the problem file ``file``; return its bytes and its decoded text.

    Raises :class:`ProblemFileError` when the file cannot be read, is larger
    than :data:`MAX_FILE_BYTES` or is not valid UTF-8.
    """
    try:
        size = os.stat(file).st_size
        if size > MAX_FILE_BYTES:
            raise ProblemFileError(file, "", f"file too large ({size} bytes; the limit is {MAX_FILE_BYTES})")
        with open(file, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except ProblemFileError:
        raise
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise ProblemFileError(file, "", f"cannot read the file ({reason})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ProblemFileError(file, "", f"file too large (over {MAX_FILE_BYTES} bytes)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ProblemFileError(
            file, "", f"not valid UTF-8 (byte 0x{data[exc.start]:02x} at offset {exc.start})", line
        ) from None
    return data, text


def looks_like_problem(file) -> bool:
    """Whether the YAML file ``file`` is meant as an empc problem: its top level has ``model``,
    ``horizon`` and ``parameters`` (:data:`PROBLEM_MARKER_KEYS`).

    Cheap and forgiving, for tools handed every YAML file of a repository (the
    pre-commit hooks): block-style keys are found by a line scan, so a problem
    with a syntax error elsewhere is still recognised (and then reported by the
    loader); a flow-style top level (``{model: ...}``) is parsed. A file that
    cannot be read counts as a problem, so that the loader reports why.
    """
    try:
        with open(file, "rb") as fh:
            text = fh.read(MAX_FILE_BYTES + 1).decode("utf-8", "replace")
    except OSError:
        return True
    if text.startswith("\ufeff"):
        text = text[1:]
    found = set(_TOP_KEY_RE.findall(text))
    if all(k in found for k in PROBLEM_MARKER_KEYS):
        return True
    if "{" not in text:
        return False
    try:
        data = yaml.safe_load(text)
    except (yaml.YAMLError, RecursionError, ValueError):
        return False
    return isinstance(data, dict) and all(k in data for k in PROBLEM_MARKER_KEYS)


# ---------------------------------------------------------------------------
# YAML → plain data with a path → line table
# ---------------------------------------------------------------------------
class _AliasFound(Exception):
    def __init__(self, mark):
        self.mark = mark


class _Loader(yaml.SafeLoader):
    """Composes nodes only; any anchor or alias aborts (no alias bombs)."""

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise _AliasFound(event.start_mark)
        return super().compose_node(parent, index)


_STR = "tag:yaml.org,2002:str"
_MAP = "tag:yaml.org,2002:map"
_SEQ = "tag:yaml.org,2002:seq"
_SCALAR_TAGS = {
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
}


def compose_text(text: str, file: str):
    """Compose YAML ``text``; return ``(data, ctx)`` with ``ctx.lines`` filled.

    A leading UTF-8 byte-order mark is ignored. ``file`` names the source in
    error messages.
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    loader = None
    try:
        try:
            loader = _Loader(text)
            node = loader.get_single_node()
        except _AliasFound as exc:
            raise ProblemFileError(file, "", "anchors and aliases are not allowed", exc.mark.line + 1) from None
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            parts = [p for p in (exc.context, exc.problem) if p]
            msg = " ".join(("YAML syntax error: " + ", ".join(parts)).split()) if parts else "YAML syntax error"
            raise ProblemFileError(file, "", msg, mark.line + 1 if mark is not None else None) from None
        except yaml.reader.ReaderError as exc:
            line = text.count("\n", 0, exc.position) + 1 if isinstance(exc.position, int) else None
            msg = f"unacceptable character #x{exc.character:04x} ({exc.reason})" if isinstance(exc.character, int) else exc.reason
            raise ProblemFileError(file, "", " ".join(str(msg).split()), line) from None
        except yaml.YAMLError as exc:
            raise ProblemFileError(file, "", " ".join(f"YAML error: {exc}".split())) from None
        except RecursionError:
            raise ProblemFileError(file, "", "YAML structure nested too deeply") from None
        if node is None:
            raise ProblemFileError(file, "", "the file is empty (expected a mapping with model:, objective:, horizon:, parameters:)", 1)
        ctx = _Ctx(file, {})
        data = _node_to_data(node, (), ctx, loader, 0)
    finally:
        if loader is not None:
            loader.dispose()
    return data, ctx


def _node_to_data(node, path, ctx, loader, depth):
    line = node.start_mark.line + 1
    ctx.lines.setdefault(path, line)
    if depth > MAX_DEPTH:
        raise ctx.err(path, "structure nested too deeply")
    if isinstance(node, yaml.ScalarNode):
        if node.tag == _STR or node.tag == "tag:yaml.org,2002:timestamp":
            return node.value
        if node.tag in _SCALAR_TAGS:
            try:
                return loader.construct_object(node, deep=True)
            except (ValueError, OverflowError, yaml.YAMLError):
                raise ctx.err(path, f"cannot read the number {_short(node.value)}") from None
        raise ctx.err(path, f"unsupported YAML tag {_short(node.tag)}")
    if isinstance(node, yaml.SequenceNode):
        if node.tag != _SEQ:
            raise ctx.err(path, f"unsupported YAML tag {_short(node.tag)}")
        out = []
        for i, item in enumerate(node.value):
            ctx.lines[path + (i,)] = item.start_mark.line + 1
            out.append(_node_to_data(item, path + (i,), ctx, loader, depth + 1))
        return out
    if isinstance(node, yaml.MappingNode):
        if node.tag != _MAP:
            raise ctx.err(path, f"unsupported YAML tag {_short(node.tag)}")
        out = {}
        for key_node, value_node in node.value:
            key_line = key_node.start_mark.line + 1
            if not isinstance(key_node, yaml.ScalarNode):
                raise ProblemFileError(ctx.file, _render_path(path), "mapping keys must be plain names", key_line)
            key = key_node.value
            if key in out:
                raise ProblemFileError(
                    ctx.file, _render_path(path + (key,)),
                    f"duplicate key (first given on line {ctx.lines[path + (key,)]})", key_line,
                )
            ctx.lines[path + (key,)] = key_line
            out[key] = _node_to_data(value_node, path + (key,), ctx, loader, depth + 1)
        return out
    raise ctx.err(path, "unsupported YAML node")  # pragma: no cover
