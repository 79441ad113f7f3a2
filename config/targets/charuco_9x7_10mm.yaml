# The ChArUco target for commissioning (docs/commissioning.md): print it with
#   viper calibrate target config/targets/charuco_9x7_10mm.yaml -o target.png
# at 10 px/mm (the PNG's stated resolution), glue it flat on a rigid plate, and measure a
# square: put the measured side into square_mm (and marker_mm scaled by the same factor).
name: charuco_9x7_10mm
squares_x: 9
squares_y: 7
square_mm: 10.0
marker_mm: 7.5
dictionary: 5X5_100
description: 90 x 70 mm; fills a third to two thirds of the simulated camera's view at 450-650 mm
