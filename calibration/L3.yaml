# Uni-axial cell calibration record (rigdaq calibration file, see README 'File formats').
rigdaq: calibration/1
cell: L3
youngs_modulus: 200.41 GPa   # Kat (2012) Table A.3, minimax fit against a reference cell
area: 0.00010421 m^2   # Kat (2012) Table A.1
dimensions: [10.02 mm, 10.4 mm]
area_nominal: false
source: "Kat (2012), Validated leaf spring suspension models, Tables A.1 and A.3"
date: 2012-01-01   # the thesis gives the year only
method: minimax
history: []
