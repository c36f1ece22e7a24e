"""The texture stage: the compiled tile kernel (samples -> linear colours -> sRGB texels) and push-pull padding."""
