"""`seascope batch`: a pipeline over a footage archive (videos, image folders, globs, manifests).

The flow follows the rest of SeaScope: `inputs` expands the arguments and plans work units
(chunks of frames), an executor (`inprocess` here, or `ray_executor` on a Ray cluster) runs
them in workers that each hold one pipeline (one model set), and `store` writes the same files
as `seascope run` plus an index over all inputs, keeping enough state to resume.
"""
