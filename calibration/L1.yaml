# Uni-axial cell calibration record (rigdaq calibration file, see README 'File formats').
rigdaq: calibration/1
cell: L1
youngs_modulus: 207.09 GPa   # Kat (2012) Table A.3, minimax fit against a reference cell
area: 100 mm^2   # nominal 10 x 10 mm section: gauges were fitted before measuring (Table A.1)
area_nominal: true
source: "Kat (2012), Validated leaf spring suspension models, Tables A.1 and A.3; area nominal (only E*A matters; E was fitted with some area)"
date: 2012-01-01   # the thesis gives the year only
method: minimax
history: []
