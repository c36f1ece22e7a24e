"""The files stage: GLB / glTF written into the input's scene, OBJ + MTL + PNG, PNG encoding; atomic writes."""
