"""Headless video of a run: scene, overlays, frames, encoding."""
