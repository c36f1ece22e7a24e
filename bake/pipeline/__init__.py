"""The bake pipeline: mesh -> atlas -> texel samples -> colours -> texture -> files.

The bake is a list of stages (`bake.pipeline.run.FILE_STAGES`), each a function over small records
(`bake.pipeline.records`); `bake_file` is the library entry the CLI calls, `bake_mesh` does the
work on a mesh held in memory.
"""

from bake.pipeline.records import BakeResult, Cut, Log, Maps
from bake.pipeline.run import (FILE_STAGES, MESH_STAGES, Stage, Watch, bake_file, bake_mesh, check_output,
                               default_output, run_stages)

__all__ = ["BakeResult", "Cut", "Log", "Maps", "FILE_STAGES", "MESH_STAGES", "Stage", "Watch", "bake_file",
           "bake_mesh", "check_output", "default_output", "run_stages"]
