"""woodbake: specimen-based wood solid textures baked into UV textures.

The method is Jiang, Zhang, Xue, "Wood Solid Texturing Based on Specimens" (2006):
a photo of a log cut through its centre line is revolved into a 3D solid texture
(eq. 1-5), the object is placed in it (eq. 6) and the specimen enlarged when the
object does not fit (eq. 7). This package bakes that solid texture into a mesh's
UV atlas so any viewer shows it.
"""

__version__ = "0.1.0"
