"""The `nlap` command line: a lazy click group; errors become one-paragraph messages, never tracebacks."""

from __future__ import annotations

import os
import sys
import traceback

import click

from nlap_local import __version__
from nlap_local.cli.lazy import LazyGroup
from nlap_local.core.errors import NlapError

COMMANDS = {
    "models": "nlap_local.cli.models:models",
    "bench": "nlap_local.cli.bench:bench",
    "generate": "nlap_local.cli.generate:generate",
    "sim": "nlap_local.cli.sim:sim",
    "tasks": "nlap_local.cli.tasks:tasks",
    "oracle": "nlap_local.cli.tasks:oracle",
    "show": "nlap_local.cli.tasks:show",
    "describe": "nlap_local.cli.describe:describe",
    "describers": "nlap_local.cli.describers:describers",
    "episode": "nlap_local.cli.episode:episode",
    "eval": "nlap_local.cli.eval:eval_command",
    "report": "nlap_local.cli.eval:report",
    "compare": "nlap_local.cli.eval:compare",
}


@click.group(cls=LazyGroup, lazy_commands=COMMANDS, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="nlap")
def cli() -> None:
    """nlap-local: reproduce "Natural Language as Policies" offline with open-weight models.

    Every command takes --help. Commands that print tables also take --json and then print
    exactly one JSON document on stdout; progress and logs go to stderr.
    """


def main(argv: list[str] | None = None) -> None:
    """Console-script entry: run the CLI and turn expected failures into short messages."""
    try:
        cli.main(args=argv, prog_name="nlap", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("Aborted.", err=True)
        sys.exit(130)
    except KeyboardInterrupt:
        click.echo("Interrupted.", err=True)
        sys.exit(130)
    except NlapError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except Exception as exc:  # the last line of defence: a bug, reported without a wall of traceback
        if os.environ.get("NLAP_DEBUG"):
            traceback.print_exc()
        click.echo(f"internal error: {type(exc).__name__}: {exc}. This is a bug in nlap-local; "
                   "rerun with NLAP_DEBUG=1 for the traceback and include it in a report.", err=True)
        sys.exit(70)
