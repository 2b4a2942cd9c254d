"""Resolution studies: profiles at many steps x shear tests at many normal stresses."""
