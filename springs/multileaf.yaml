# rigdaq spring file (schema spring/1): the blade stack of a leaf spring, read by
# `rigdaq stiffness SPRING` for the theoretical stiffness of Kat (2012) Appendix B.
# Units SI unless a unit is written.
#
# From the thesis (digest section 0, Table B.5): 8 blades, 3 of them full length, uniform section
# 76 mm wide x 14 mm thick; hangers at Table 2.1 "Normal"; a 0.22 m physical clamp, 0.1 m as an
# intermediate clamp length (digest section 8).
# ASSUMED (the thesis's blade lengths are in lost figures): the five shorter blades are
# graduated in even steps between the clamp and the hanger, each reaching the distance from the
# axle centre given below (front steps 65 mm, rear 60 mm). With these, the layered stiffness
# with no clamping comes out at about 1.3 MN/m, the measured range of the multi-leaf spring's
# layered lines (rigs/sim/multileaf.sim.yaml: kL 1.56, kUL 1.30 MN/m).
rigdaq: spring/1
name: multi-leaf
description: "multi-leaf trailer spring of Kat (2012): 8 blades, 3 full length, 76 x 14 mm"
youngs_modulus: 207 GPa          # spring steel (Appendix B example value)
blade: {width: 76 mm, thickness: 14 mm}
hangers: {front: 510 mm, rear: 478 mm}   # Table 2.1 Normal: axle centre to hanger contact
clamp:
  length: 220 mm                 # physical clamp (U-bolts and seat), centred on the axle
  intermediate: 100 mm           # the "intermediate" clamping assumption of Appendix B
stiffening_factor: 1.25          # SAE Eq B.3: untapered ends, three full-length blades
blades:                          # longest first; reach = distance from the axle centre
  - {count: 3, front: full, rear: full}      # full length: past both hangers
  - {count: 1, front: 435 mm, rear: 410 mm}  # ASSUMED reaches from here on
  - {count: 1, front: 370 mm, rear: 350 mm}
  - {count: 1, front: 305 mm, rear: 290 mm}
  - {count: 1, front: 240 mm, rear: 230 mm}
  - {count: 1, front: 175 mm, rear: 170 mm}
