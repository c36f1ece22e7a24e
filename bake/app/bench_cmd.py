"""`woodbake bench`: the benchmark's tables (bake.app.bench), printed and optionally kept as JSON."""

from __future__ import annotations

from pathlib import Path

import click

from bake.files import dumps_json, finite_or_none


@click.command("bench")
@click.option("--full", is_flag=True, help="The whole grid: 1k/20k/100k faces x 1024/2048/4096 x 1/16/64 samples.")
@click.option("--repeats", type=int, default=3, show_default=True, help="Runs per configuration (medians are shown).")
@click.option("--big", is_flag=True, help="Also bake 8192² at 16 samples (peak RSS check).")
@click.option("--unwrap", "unwrap_only", is_flag=True,
              help="Only the unwrap table: --charts fast vs xatlas per mesh (generated meshes, and the shared "
                   "test meshes where they are).")
@click.option("--xatlas-options", "xatlas_options", is_flag=True, help="Only the xatlas chart/pack option trade-off table.")
@click.option("--json", "as_json", type=click.Path(path_type=Path), default=None, help="Also write all figures as JSON here.")
def bench_cmd(full, repeats, big, unwrap_only, xatlas_options, as_json):
    """Benchmark: kernel samples/s vs plain numpy, stage times, peak RSS, cold vs warm compile cache."""
    from bake.app import bench  # lazy: the benchmark (trimesh, its mesh generators) only for this verb

    if unwrap_only:
        result = bench.unwrap_charts(repeats=repeats, echo=click.echo)
    elif xatlas_options:
        result = bench.unwrap_tradeoffs(repeats=repeats, echo=click.echo)
    else:
        result = bench.run(full=full, repeats=repeats, big=big, echo=click.echo)
    if as_json:
        as_json.write_text(dumps_json(finite_or_none(result), indent=1, default=str))
