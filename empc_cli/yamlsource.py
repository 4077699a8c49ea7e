"""Read a YAML problem source into plain data with a key-path → line table.

This module is the YAML side of :mod:`empc_cli.loader`:

* :func:`read_source` reads a problem file, enforcing the size limit
  (:data:`MAX_FILE_BYTES`), UTF-8 decoding and that the file is a regular
  file (a FIFO or a device is refused without being read, so nothing blocks);
* :func:`compose_text` composes the YAML text with a safe loader that rejects
  anchors and aliases, more than :data:`MAX_YAML_NODES` values, nesting deeper
  than :data:`MAX_DEPTH`, duplicate keys and non-core tags, and turns the node
  tree into plain ``dict``/``list``/scalar data while recording the line of
  every key path in the returned error context (:class:`~empc_cli.schema._Ctx`).
  The limits are checked while the events stream in, so a hostile file is
  refused before its node tree is built. The YAML events come from libyaml
  when PyYAML has it (about 5× faster), else from PyYAML's pure-Python parser.

Errors are raised as :class:`~empc_cli.errors.ProblemFileError`. Building a
:class:`~empc_cli.problem.Problem` from the data is left to the loader.
"""

from __future__ import annotations

import errno
import os
import re
import stat

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.resolver import Resolver

from .errors import ProblemFileError
from .schema import _Ctx, _render_path, _short

MAX_FILE_BYTES = 1_000_000
#: Deepest nesting of lists/mappings (the top-level mapping is level 0).
MAX_DEPTH = 64
#: Most YAML values (scalars, lists and mappings, keys included) in one file.
MAX_YAML_NODES = 100_000

#: The top-level keys that make a YAML file an empc problem (see :func:`looks_like_problem`).
PROBLEM_MARKER_KEYS = ("model", "horizon", "parameters")
_TOP_KEY_RE = re.compile(r"""^(?:"|')?([A-Za-z_]\w*)(?:"|')?[ \t]*:(?:[ \t]|$)""", re.M)


_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _open_regular(file):
    """``(fd, size)`` of the regular file ``file``, opened for reading; OSError for anything else.

    The file is opened non-blocking, so that opening a FIFO without a writer
    returns at once, and then refused unless it is a regular file (FIFOs and
    devices such as ``/dev/zero`` could block or never end).
    """
    fd = os.open(file, _OPEN_FLAGS)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
            raise OSError(errno.EINVAL, f"it is {kind}, not a regular file" if kind.startswith("a ") else kind)
    except BaseException:
        os.close(fd)
        raise
    return fd, st.st_size


def read_source(file: str) -> tuple[bytes, str]:
    """Read the problem file ``file``; return its bytes and its decoded text.

    Raises :class:`ProblemFileError` when the file cannot be read, is not a
    regular file, is larger than :data:`MAX_FILE_BYTES` or is not valid UTF-8.
    """
    try:
        fd, size = _open_regular(file)
        with os.fdopen(fd, "rb") as fh:
            if size > MAX_FILE_BYTES:
                raise ProblemFileError(file, "", f"file too large ({size} bytes; the limit is {MAX_FILE_BYTES})")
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
        fd, _size = _open_regular(file)
        with os.fdopen(fd, "rb") as fh:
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


class _LimitExceeded(Exception):
    def __init__(self, mark, path, message):
        self.mark = mark
        self.path = path
        self.message = message


class _GuardedComposer(Composer):
    """Composes nodes only; any anchor or alias aborts (no alias bombs), and so
    do more than :data:`MAX_YAML_NODES` nodes or nesting deeper than :data:`MAX_DEPTH`
    (checked as the events arrive, before the rest of the file is read)."""

    def __init__(self):
        super().__init__()
        self._nodes = 0
        self._depth = 0  # collections being composed (the top-level one is level 0, depth 1)
        self._path = []  # their key path, for messages

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise _AliasFound(event.start_mark)
        # Composer passes the item index in a sequence, the key node in a mapping, None for a key
        if isinstance(index, int):
            part = (index,)
        elif isinstance(index, yaml.ScalarNode):
            part = (index.value,)
        else:
            part = ()
        self._nodes += 1
        if self._nodes > MAX_YAML_NODES:
            raise _LimitExceeded(event.start_mark, tuple(self._path) + part,
                                 f"too many YAML values (the limit is {MAX_YAML_NODES})")
        if not isinstance(event, yaml.CollectionStartEvent):
            return super().compose_node(parent, index)
        self._depth += 1
        self._path.extend(part)
        try:
            if self._depth > MAX_DEPTH + 1:
                raise _LimitExceeded(event.start_mark, tuple(self._path), f"structure nested too deeply (more than {MAX_DEPTH} levels)")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1
            del self._path[len(self._path) - len(part):]


class _PyLoader(yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser, _GuardedComposer,
                SafeConstructor, Resolver):
    """PyYAML's pure-Python parser with the guarded composer."""

    positions_are_bytes = False

    def __init__(self, stream):
        yaml.reader.Reader.__init__(self, stream)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)
        _GuardedComposer.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)


try:
    from yaml._yaml import CParser as _CParser
except ImportError:  # PyYAML without libyaml
    _Loader = _PyLoader
else:

    class _CLoader(_GuardedComposer, _CParser, SafeConstructor, Resolver):
        """libyaml's parser (events) with the guarded composer (in Python, first in the MRO)."""

        positions_are_bytes = True  # ReaderError.position is a byte offset into the UTF-8 text

        def __init__(self, stream):
            _CParser.__init__(self, stream)
            _GuardedComposer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)

    _Loader = _CLoader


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
        except _LimitExceeded as exc:
            raise ProblemFileError(file, _render_path(exc.path), exc.message, exc.mark.line + 1) from None
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            parts = [p for p in (exc.context, exc.problem) if p]
            msg = " ".join(("YAML syntax error: " + ", ".join(parts)).split()) if parts else "YAML syntax error"
            raise ProblemFileError(file, "", msg, mark.line + 1 if mark is not None else None) from None
        except yaml.reader.ReaderError as exc:
            line = None
            if isinstance(exc.position, int):
                before = text.encode("utf-8", "surrogatepass")[: exc.position] if _Loader.positions_are_bytes else text[: exc.position]
                line = before.count(b"\n" if isinstance(before, bytes) else "\n") + 1
            msg = f"unacceptable character #x{exc.character:04x} ({exc.reason})" if isinstance(exc.character, int) else exc.reason
            raise ProblemFileError(file, "", " ".join(str(msg).split()), line) from None
        except yaml.YAMLError as exc:
            raise ProblemFileError(file, "", " ".join(f"YAML error: {exc}".split())) from None
        except RecursionError:
            raise ProblemFileError(file, "", "YAML structure nested too deeply") from None
        except UnicodeEncodeError as exc:  # a lone surrogate in text given as str (libyaml reads UTF-8)
            line = text.count("\n", 0, exc.start) + 1
            raise ProblemFileError(file, "", f"not valid Unicode text (lone surrogate U+{ord(text[exc.start]):04X})", line) from None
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
        raise ctx.err(path, f"structure nested too deeply (more than {MAX_DEPTH} levels)")
    if isinstance(node, yaml.ScalarNode):
        if node.tag == _STR or node.tag == "tag:yaml.org,2002:timestamp":
            return node.value
        if node.tag in _SCALAR_TAGS:
            try:
                return loader.construct_object(node, deep=True)
            except (ValueError, OverflowError, KeyError, IndexError, yaml.YAMLError):
                # e.g. ``!!int ""`` or ``!!bool maybe``: PyYAML's constructors raise IndexError/KeyError there
                what = "boolean" if node.tag.endswith(":bool") else "number"
                raise ctx.err(path, f"cannot read the {what} {_short(node.value)}") from None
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
