"""assistdress package."""
