"""`nlap bench`: the benchmarks, one subcommand per part of the loop (added as the parts land)."""

from __future__ import annotations

import click

from nlap_local.cli.lazy import LazyGroup

BENCHMARKS: dict[str, str] = {"sim": "nlap_local.cli.sim:bench_sim", "backends": "nlap_local.cli.bench_backends:backends",
                              "fuzz": "nlap_local.cli.fuzz:bench_fuzz",
                              "episode": "nlap_local.cli.bench_episode:bench_episode",
                              "throughput": "nlap_local.cli.bench_throughput:bench_throughput",
                              "reuse": "nlap_local.cli.bench_reuse:bench_reuse",
                              "stages": "nlap_local.cli.bench_stages:bench_stages",
                              "viewer": "nlap_local.cli.bench_viewer:bench_viewer",
                              "describers": "nlap_local.cli.bench_describers:bench_describers",
                              "rows": "nlap_local.cli.bench_rows:bench_rows",
                              "all": "nlap_local.cli.bench_all:bench_all"}


@click.group(cls=LazyGroup, lazy_commands=BENCHMARKS)
def bench() -> None:
    """Benchmarks that measure and print (medians over repetitions). `make bench` runs them all."""
