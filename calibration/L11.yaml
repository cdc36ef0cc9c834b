# Uni-axial cell calibration record (rigdaq calibration file, see README 'File formats').
rigdaq: calibration/1
cell: L11
youngs_modulus: null   # never calibrated in Kat (2012): calibrate before assigning this cell
area: 0.00009900 m^2   # Kat (2012) Table A.1
dimensions: [10.01 mm, 9.89 mm]
area_nominal: false
source: "Kat (2012), Validated leaf spring suspension models, Tables A.1 and A.3"
date: 2012-01-01   # the thesis gives the year only
method: none
history: []
