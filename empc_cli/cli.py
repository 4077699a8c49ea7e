"""The ``empc`` command line: a thin typer layer over :mod:`empc_cli.api`.

Exit codes: 0 ok · 1 verification found a mismatch or a stale export ·
2 bad input or usage (and internal errors, reported in one line) · 130 interrupted.
"""

from __future__ import annotations

import signal
import sys


def _interrupted_while_starting(signum, frame):
    """Ctrl-C while the CLI's modules are still loading: one line, exit 130, no import traceback."""
    print("error: interrupted", file=sys.stderr, flush=True)
    raise SystemExit(130)


def _starting_as_cli() -> bool:
    """Whether this process is ``python -m empc_cli`` or the ``empc`` console script (not a library user)."""
    main = sys.modules.get("__main__")
    if getattr(getattr(main, "__spec__", None), "name", None) == "empc_cli.__main__":
        return True
    script = str(getattr(main, "__file__", "") or "").replace("\\", "/").rsplit("/", 1)[-1].lower()
    return "empc_cli.__main__" in sys.modules and script in ("empc", "empc.exe", "empc-script.py")


_AS_CLI = _starting_as_cli()


# Loading typer, rich, numpy and the commands takes a noticeable fraction of a second; a Ctrl-C
# then would otherwise print an import traceback. The handler is put back below, and main()
# installs the one used while a command runs.
_startup_sigint = None
if _AS_CLI and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
    try:
        _startup_sigint = signal.signal(signal.SIGINT, _interrupted_while_starting)
    except ValueError:  # not the main thread
        _startup_sigint = None

import typer  # noqa: E402

from .commands import check_export as _check_export  # noqa: E402
from .commands import export as _export  # noqa: E402
from .commands import info as _info  # noqa: E402
from .commands import plot as _plot  # noqa: E402
from .commands import plugins as _plugins  # noqa: E402
from .commands import schema as _schema  # noqa: E402
from .commands import simulate as _simulate  # noqa: E402
from .commands import solve as _solve  # noqa: E402
from .commands import verify as _verify  # noqa: E402

app = typer.Typer(
    name="empc",
    help="Explicit MPC: solve a YAML MPC problem into a piecewise-affine law, export it, verify it.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

app.command("solve")(_solve.solve)
app.command("export")(_export.export)
app.command("verify")(_verify.verify)
app.command("plugins")(_plugins.plugins)
app.command("info")(_info.info)
app.command("simulate")(_simulate.simulate)
app.command("check-export")(_check_export.check_export)
app.command("schema")(_schema.schema)
app.command("plot")(_plot.plot)


def _print_version(value: bool) -> None:
    """``--version``: an eager option, so it works without a command."""
    if value:
        from . import __version__

        print(f"empc {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", help="Print the empc version and exit.", is_eager=True,
                                       callback=_print_version, expose_value=True)) -> None:
    """empc — explicit model predictive control."""


if _startup_sigint is not None:
    signal.signal(signal.SIGINT, _startup_sigint)


def main(argv=None) -> int:
    """Console entry point. Usage errors exit 2 (typer), library errors are mapped
    by each command's :func:`~empc_cli.commands.common.guarded`, Ctrl-C exits 130
    with the one line ``error: interrupted`` (whatever the command was doing:
    typer turns a Ctrl-C outside ``guarded`` into a silent exit 130, pyomo into
    a RuntimeError; both are caught here or in ``guarded``)."""
    from .commands import common

    common.reset_interrupt()
    restore = common.install_interrupt_handling()
    try:
        try:
            app(args=argv, prog_name="empc")
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        except KeyboardInterrupt:
            code = 130
        if code == 130 or common.interrupt_received():
            common.mark_interrupt_handled()
            common.report_interrupt()
            code = 130
            if _AS_CLI:
                _exit_now(code)
        return code
    except KeyboardInterrupt:  # a second Ctrl-C while reporting the first
        common.mark_interrupt_handled()
        common.report_interrupt()
        if _AS_CLI:
            _exit_now(130)
        return 130
    finally:
        common.mark_interrupt_handled()  # stops the repeater before the old handler is back
        restore()


def _exit_now(code: int) -> None:
    """End the empc process with ``code`` now, after the atexit handlers and a flush.

    Needed for 130 to be the status a parent process sees: once a KeyboardInterrupt has
    escaped a ``PyRun_*`` call inside some C extension (a Ctrl-C landing in scipy's import
    does), CPython ends the process by re-raising SIGINT at exit (status -2, not 130), even
    though empc caught the interrupt and returned 130.
    """
    import atexit
    import os

    try:
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:
                pass
        os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
