"""The sensing CPU: camera sources, human search and blue-glove tracking (SSGA-1)."""
