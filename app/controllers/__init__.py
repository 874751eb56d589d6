"""Widget intents -> geometry calls -> commands; background workers for long stages."""
