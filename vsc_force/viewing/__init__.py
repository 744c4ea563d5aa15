"""meshcat viewing of contact motion: live, or as a standalone HTML page."""
