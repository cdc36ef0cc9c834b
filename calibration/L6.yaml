# Uni-axial cell calibration record (rigdaq calibration file, see README 'File formats').
rigdaq: calibration/1
cell: L6
youngs_modulus: 208.4 GPa   # Kat (2012) Table A.3, minimax fit against a reference cell
area: 0.00009751 m^2   # Kat (2012) Table A.1
dimensions: [9.93 mm, 9.82 mm]
area_nominal: false
source: "Kat (2012), Validated leaf spring suspension models, Tables A.1 and A.3"
date: 2012-01-01   # the thesis gives the year only
method: minimax
history: []
