"""Options and error handling shared by every command."""

from __future__ import annotations

import json
import sys
import traceback
from contextlib import contextmanager
from pathlib import Path

import typer
from rich.console import Console

from ..errors import EmpcError

DebugOpt = typer.Option(False, "--debug", help="Show tracebacks on errors.")
QuietOpt = typer.Option(False, "--quiet", "-q", help="Print only errors.")
JsonOpt = typer.Option(False, "--json", help="Machine-readable JSON on stdout.")
OutOpt = typer.Option(Path("out"), "--out", "-o", help="Directory for partitions and generated code.")

console = Console(stderr=True, highlight=False)
stdout = Console(highlight=False)


def fail(message: str, code: int = 2):
    """Print ``error: message`` as one line on stderr and exit with ``code``."""
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    raise typer.Exit(code)


@contextmanager
def guarded(debug: bool = False):
    """Turn library errors into one-line messages and exit codes (tracebacks only with --debug)."""
    try:
        yield
    except typer.Exit:
        raise
    except EmpcError as exc:
        if debug:
            traceback.print_exc()
        fail(exc.one_line(), exc.exit_code)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        raise typer.Exit(130)
    except Exception as exc:  # a bug: still one line unless --debug
        if debug:
            traceback.print_exc()
        fail(f"internal error: {type(exc).__name__}: {exc} (run with --debug for a traceback)", 2)


def emit_json(obj) -> None:
    """Write ``obj`` as JSON on stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")


def is_problem_file(path: Path) -> bool:
    return path.suffix.lower() in (".yaml", ".yml")
