"""The wood solid texture (eq. 1-6): the contract in numpy and compiled form, the placement (eq. 6), area-sampling prefilters."""
