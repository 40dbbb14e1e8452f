"""Live hardware, one optional extra each: the terminal's keys (:mod:`.terminal`), a joystick through pygame
(:mod:`.joystick`), a RealSense depth camera or its recordings (:mod:`.realsense`), a microphone
(:mod:`.microphone`). Each imports its library lazily and says how to install it when it is missing."""
