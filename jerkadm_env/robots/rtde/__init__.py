"""A UR e-series robot over RTDE (:mod:`.plant`) and a double of ur_rtde over the MuJoCo plant (:mod:`.double`)."""
