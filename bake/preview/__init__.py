"""Headless Phong previews of baked assets (CPU rasteriser and trilinear texture sampling)."""
