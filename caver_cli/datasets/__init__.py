"""Datasets the toolkit reads: ObjectFolder 2.0 and ObjectFolder Real (for ``caver fit-weights``),
their meshes and AudioNet checkpoints, and a small fixture in the ObjectFolder 2.0 layout."""
