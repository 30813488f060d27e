# ROS map_server description of Freiburg52_scan.png (ipa_coverage_planning test map, 0.05 m per pixel).
# Written for hybridmap: the ipa maps ship without a YAML. Free = grey >= 250 (the ipa client's rule):
# occupancy (255 - grey) / 255 < free_thresh = 0.02 holds exactly for grey >= 250. The light-grey walls
# (grey 211) and the grey outside (grey 180) are then unknown, i.e. not free.
image: Freiburg52_scan.png
resolution: 0.05
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.02
mode: trinary
