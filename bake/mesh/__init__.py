"""The mesh stage: load any supported format (glTF with its scene), drop what cannot be baked, repair."""
