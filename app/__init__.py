"""DualPose application: document model, undo commands, controllers, main window and CLI."""

__version__ = "0.1.0"
