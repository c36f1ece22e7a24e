"""Run woodbake's benchmark (same as `woodbake bench`): python benchmarks/bench.py [--full] [--repeats N] [--unwrap]."""

import sys

from bake.app.cli import cli

if __name__ == "__main__":
    cli(["bench", *sys.argv[1:]])
