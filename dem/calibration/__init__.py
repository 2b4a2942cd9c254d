"""Virtual calibration tests (UCS, biaxial, Brazilian) and automatic calibration of a bonded-particle
material (:mod:`dem.calibration.rock`) and of the smooth-joint model (:mod:`dem.calibration.joint`).

References
----------
.. [1] Potyondy, D.O. & Cundall, P.A. (2004). A bonded-particle model for rock. Int. J. Rock Mech.
   Min. Sci. 41:1329–1364, doi:10.1016/j.ijrmms.2004.09.011, sections 3–4.
"""
from .lab_tests import (apply_micro_parameters, biaxial_test, brazilian_test, disk_vessel, make_specimen,
                    ucs_test)

__all__ = ["make_specimen", "apply_micro_parameters", "disk_vessel", "ucs_test", "biaxial_test",
           "brazilian_test"]
