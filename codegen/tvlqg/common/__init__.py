"""Shared helpers of every layer: errors, atomic writes, C literals and names, limits, data files."""
