"""vco package."""
