"""Options and error handling shared by every command."""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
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


class _StderrConsole(Console):
    """The stderr console, without the bare blank line rich's ``Progress`` prints when it stops on a
    non-interactive stream (a pipe, a log file), so an interrupted or failed command prints only its
    ``error:`` line there. No empc command prints a bare ``console.print()`` itself."""

    def print(self, *objects, **kwargs) -> None:
        if not objects and not kwargs and not self.is_interactive:
            return
        super().print(*objects, **kwargs)


console = _StderrConsole(stderr=True, highlight=False)
stdout = Console(highlight=False)


def fail(message: str, code: int = 2):
    """Print ``error: message`` as one line on stderr and exit with ``code``."""
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    raise typer.Exit(code)


# ----------------------------------------------------------------- Ctrl-C
class _Interrupt:
    """Whether the empc process got SIGINT, whether empc has taken it in hand (is exiting),
    and whether ``error: interrupted`` was printed."""

    received = False
    handled = False
    reported = False
    lock = threading.Lock()


_REPEAT_S = 0.25  # how often a swallowed Ctrl-C is raised again


def reset_interrupt() -> None:
    with _Interrupt.lock:
        _Interrupt.received = _Interrupt.handled = _Interrupt.reported = False


def mark_interrupt_handled() -> None:
    """empc is exiting because of the interrupt: later SIGINTs are ignored so clean-up can finish."""
    with _Interrupt.lock:
        _Interrupt.handled = True


def interrupt_received() -> bool:
    return _Interrupt.received


def report_interrupt() -> None:
    """Print ``error: interrupted`` on stderr, once per run."""
    if not _Interrupt.reported:
        _Interrupt.reported = True
        print("error: interrupted", file=sys.stderr, flush=True)


def _on_sigint(signum, frame):
    if _Interrupt.handled:
        return  # already exiting because of an earlier Ctrl-C
    if not _Interrupt.received:
        _Interrupt.received = True
        _start_repeater()
    raise KeyboardInterrupt


def _start_repeater() -> None:
    """Raise the interrupt again every few tenths of a second until empc acts on it.

    Some libraries catch a KeyboardInterrupt and carry on: highspy (through pyomo) stops
    the current MILP solve and reports an error status, so ``empc verify`` would move on to
    the next sample and a single Ctrl-C would be lost.
    """
    pid = os.getpid()

    def repeat() -> None:
        while True:
            time.sleep(_REPEAT_S)
            with _Interrupt.lock:
                if _Interrupt.handled:
                    return
                try:
                    os.kill(pid, signal.SIGINT)
                except OSError:
                    return

    threading.Thread(target=repeat, name="empc-interrupt", daemon=True).start()


def install_interrupt_handling():
    """For the ``empc`` process (:func:`empc_cli.cli.main`): note every SIGINT before raising
    KeyboardInterrupt as Python does, and keep thread tracebacks quiet once interrupted.

    Noting it matters because some libraries turn the KeyboardInterrupt into another error
    (pyomo's output capture raises ``RuntimeError: KeyboardInterrupt ...``) or leave a
    helper thread failing on a closed pipe. Returns a function that undoes both.
    """
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous_handler = signal.signal(signal.SIGINT, _on_sigint)
    previous_hook = threading.excepthook

    def hook(args):
        if not _Interrupt.received:
            previous_hook(args)

    threading.excepthook = hook

    def restore() -> None:
        signal.signal(signal.SIGINT, previous_handler)
        threading.excepthook = previous_hook

    return restore


def _caused_by_interrupt(exc: BaseException) -> bool:
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _exit_interrupted():
    mark_interrupt_handled()
    report_interrupt()
    raise typer.Exit(130)


@contextmanager
def guarded(debug: bool = False):
    """Turn library errors into one-line messages and exit codes (tracebacks only with --debug).

    Ctrl-C exits 130 with the one line ``error: interrupted``, also when a library wrapped
    the KeyboardInterrupt in an error of its own.
    """
    try:
        yield
    except typer.Exit:
        raise
    except KeyboardInterrupt:
        _exit_interrupted()
    except Exception as exc:
        if _Interrupt.received or _caused_by_interrupt(exc):
            if debug:
                traceback.print_exc()
            _exit_interrupted()
        if debug:
            traceback.print_exc()
        if isinstance(exc, EmpcError):
            fail(exc.one_line(), exc.exit_code)
        # a bug: still one line unless --debug
        fail(f"internal error: {type(exc).__name__}: {exc} (run with --debug for a traceback)", 2)


def emit_json(obj) -> None:
    """Write ``obj`` as JSON on stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")


def is_problem_file(path: Path) -> bool:
    return path.suffix.lower() in (".yaml", ".yml")
