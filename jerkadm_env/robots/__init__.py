"""The UR3e: kinematics, the gravity model, the force estimate (34), and its two plants.

- :mod:`.kinematics`, :mod:`.gravity`, :mod:`.sensing`: the robot's description and what the
  loop computes from its readings (numpy, numba);
- :mod:`.sim`: the MuJoCo plant behind ur_rtde's calls, and its compiled kernels;
- :mod:`.rtde`: a real robot over ur_rtde, and a double of ur_rtde over the MuJoCo plant.

The robots import only :mod:`jerkadm_env.control`.
"""
