"""tirenet: tire-road friction estimation and friction-aware chassis control.

Implements and extends Singh & Taheri (2015), *Estimation of tire-road friction
coefficient and its application in chassis control systems*, Systems Science &
Control Engineering 3:1, 39-61, doi:10.1080/21642583.2014.985804.

Sign convention (the paper's, used by every public function in tirenet)
-----------------------------------------------------------------------
- slip ratio ``(Omega*Re - Vx)/Vx``: negative when braking, positive when driving;
- ``Fx`` has the sign of the slip ratio;
- ``Fy`` opposes the slip angle (positive slip angle -> negative ``Fy``);
- the aligning moment ``Mz`` has the sign of the slip angle at small angles.

Magic Formula ``.tir`` files are written in ISO-W; they are converted at the
edge, in :mod:`tirenet.tire.magic_formula`.
"""

__version__ = "0.1.0"
