"""The simulated UR3e: the MuJoCo plant (:mod:`.plant`) and its compiled bookkeeping (:mod:`.kernels`)."""
