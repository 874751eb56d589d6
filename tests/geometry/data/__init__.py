"""Helpers for mesh tests: the table of ``shared/data/SOURCES.md`` and small constructed meshes."""
