"""Test tooling: headless Chromium, synthetic viewer motions."""
