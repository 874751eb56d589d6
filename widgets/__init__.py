"""Reusable Qt/pyvistaqt views: viewport, stroke capture, timeline dock, panels.

Never imports app.
"""
