"""The ``empc`` command line: a thin typer layer over :mod:`empc_cli.api`.

Exit codes: 0 ok · 1 verification found a mismatch or a stale export ·
2 bad input or usage (and internal errors, reported in one line) · 130 interrupted.
"""

from __future__ import annotations

import sys

import typer

from .commands import check_export as _check_export
from .commands import export as _export
from .commands import info as _info
from .commands import plugins as _plugins
from .commands import schema as _schema
from .commands import simulate as _simulate
from .commands import solve as _solve
from .commands import verify as _verify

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


@app.callback()
def _root(version: bool = typer.Option(False, "--version", help="Print the empc version and exit.", is_eager=True)) -> None:
    """empc — explicit model predictive control."""
    if version:
        from . import __version__

        print(f"empc {__version__}")
        raise typer.Exit(0)


def main(argv=None) -> int:
    """Console entry point. Usage errors exit 2 (typer), library errors are mapped
    by each command's :func:`~empc_cli.commands.common.guarded`, Ctrl-C exits 130."""
    try:
        app(args=argv, prog_name="empc")
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
