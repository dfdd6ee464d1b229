"""The core data layer: the typed data that passes between the pipeline's stages.

Every other stage depends on ``core``; ``core`` depends on nothing of the package but
its shared utilities (errors, file I/O). Units and frames are stated on each type.
"""
