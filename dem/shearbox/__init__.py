"""Virtual direct shear test of a rock joint (physics.md sections 3, 6, 7, 8).

:mod:`dem.shearbox.sample` builds the two-block sample along a joint profile (two joint-genesis
approaches), :mod:`dem.shearbox.direct_shear` seats and shears it under CNL or CNS and records the
histories, :mod:`dem.shearbox.cli` is the ``jointlab shear`` command.
"""
