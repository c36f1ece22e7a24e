"""Texel samples: per-triangle texel -> texture-space maps, tile lists, sub-sample and gutter owners."""
