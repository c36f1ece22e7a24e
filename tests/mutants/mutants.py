"""Deliberate bugs the test suite must catch. Each is a list of exact textual patches
(file under the repo, old text, new text); every `old` must occur exactly once in its file.

`tests` optionally names the fast subset that catches it (default: run.FAST), `select` a pytest -k
expression; `python_only` marks a mutant that changes no numba-compiled code (see run.py)."""

MUTANTS = [
    # --- the first five -------------------------------------------------------------------------
    dict(name="kernel-u1-u2-swapped", why="u1/u2 swapped in the compiled kernel",
         patches=[("bake/wood/model.py", "        u1[s] = centre_u - rr\n        u2[s] = centre_u + rr\n",
                   "        u1[s] = centre_u + rr\n        u2[s] = centre_u - rr\n")]),
    dict(name="kernel-perturbation-dropped", why="perturbation dropped in the kernel",
         patches=[("bake/wood/model.py", "        rr = u1[s] * (_F1 + u2[s])", "        rr = u1[s]")]),
    dict(name="pipeline-amps-zeroed", python_only=True, why="perturbation amplitudes zeroed in the pipeline (outside the kernel)",
         patches=[("bake/pipeline/stages.py", "    amps, freqs = params.terms()\n",
                   "    amps, freqs = params.terms()\n    amps = amps * np.float32(0.0)\n")]),
    dict(name="srgb-average", why="samples averaged in sRGB instead of linear light",
         patches=[("bake/texture/bake.py", "@njit(cache=True, error_model=\"numpy\")\ndef _bake_tile(",
                   "@njit(cache=True, inline='always')\ndef _srgb_f(c):\n"
                   "    c = min(max(c, 0.0), 1.0)\n"
                   "    return 12.92 * c if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055\n\n\n"
                   "@njit(cache=True, inline='always')\ndef _q8(c):\n"
                   "    return np.uint8(min(255.0, max(0.0, c * 255.0 + 0.5)))\n\n\n"
                   "@njit(cache=True, error_model=\"numpy\")\ndef _bake_tile("),
                  ("bake/texture/bake.py", "                ar += r\n                ag += g\n                ab += b\n",
                   "                ar += _srgb_f(r)\n                ag += _srgb_f(g)\n"
                   "                ab += _srgb_f(b)\n"),
                  ("bake/texture/bake.py", "rgb[k, i, 0] = encode_srgb8_lut(lut, thr, ar * inv)", "rgb[k, i, 0] = _q8(ar * inv)"),
                  ("bake/texture/bake.py", "rgb[k, i, 1] = encode_srgb8_lut(lut, thr, ag * inv)", "rgb[k, i, 1] = _q8(ag * inv)"),
                  ("bake/texture/bake.py", "rgb[k, i, 2] = encode_srgb8_lut(lut, thr, ab * inv)", "rgb[k, i, 2] = _q8(ab * inv)")]),
    dict(name="gutters-not-evaluated", why="gutter texels not evaluated (left to push-pull)",
         patches=[("bake/texture/bake.py", "                owner = gut[k - y0, i - x0]\n",
                   "                owner = -1\n")]),
    # --- our own --------------------------------------------------------------------------------
    dict(name="centre-u-ignored", python_only=True, why="--centre-u / the catalogue centre line ignored (w_s / 2 used)",
         patches=[("bake/pipeline/stages.py", "wood = (plan, options.samples, spec.pixels, spec.uc,",
                   "wood = (plan, options.samples, spec.pixels, spec.width / 2.0,")]),
    dict(name="v-sign-flipped", why="v = h_s/2 - z instead of + z",
         patches=[("bake/wood/model.py", "        v[s] = half_h + pz[s]", "        v[s] = half_h - pz[s]")]),
    dict(name="theta-not-folded", why="theta = atan2(y, x), not atan2(|y|, x)",
         patches=[("bake/wood/model.py", "        wt[s] = atan2_pos(abs(y), x)", "        wt[s] = atan2_pos(y, x)")]),
    dict(name="tilt-sign", python_only=True, why="eq. 6 tilt rotates the other way",
         patches=[("bake/wood/placement.py", "[0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]",
                   "[0, math.cos(t), math.sin(t)], [0, -math.sin(t), math.cos(t)]")]),
    dict(name="offset-before-rotation", python_only=True, why="eq. 6 offset applied before the rotation",
         patches=[("bake/wood/placement.py", "b = self.scale * (np.array([self.offset[0], self.offset[1], 0.0]) - rot @ perm",
                   "b = self.scale * (rot @ np.array([self.offset[0], self.offset[1], 0.0]) - rot @ perm")]),
    dict(name="axis-permutation-x", python_only=True, why="axis x permuted to (z, y, x) instead of (y, z, x)",
         patches=[("bake/wood/placement.py", '"x": (1, 2, 0)', '"x": (2, 1, 0)')]),
    dict(name="srgb-lut-off-by-one", why="sRGB encode table one code too high",
         patches=[("bake/colour.py", 'np.arange(4097) / 4096.0, side="right") - 1', 'np.arange(4097) / 4096.0, side="right")')]),
    dict(name="bilinear-fraction-swapped", why="bilinear weights of the specimen tap reversed in x",
         patches=[("bake/wood/model.py", "    gx = _F1 - fx\n", "    gx = fx\n    fx = _F1 - gx\n")]),
    dict(name="pad-overwrites-covered", why="push-pull writes into covered texels",
         patches=[("bake/texture/pad.py", "            if flag[y, x] == 0:\n", "            if flag[y, x] != 2:\n")]),
    dict(name="subsample-not-centred", why="sub-samples at cell corners, not cell centres",
         patches=[("bake/texture/bake.py", "            sx = i + (a + 0.5) * inv_n\n", "            sx = i + a * inv_n\n")]),
]
