"""A click group whose subcommands are imported only when used (keeps `nlap --help` fast and light)."""

from __future__ import annotations

from typing import Any

import click

from nlap_local.core.registry import load_attr


class LazyGroup(click.Group):
    """Subcommands come from a table name -> "module:attr" and are imported on first use."""

    def __init__(self, *args: Any, lazy_commands: dict[str, str] | None = None, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.lazy_commands = dict(lazy_commands or {})

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*super().list_commands(ctx), *self.lazy_commands})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in self.lazy_commands:
            command = load_attr(self.lazy_commands[cmd_name])
            if not isinstance(command, click.Command):
                raise TypeError(f"{self.lazy_commands[cmd_name]} is not a click command")
            return command
        return super().get_command(ctx, cmd_name)
