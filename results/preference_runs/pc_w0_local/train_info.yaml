num_timesteps: 200704
resumed_from: 0
resumes: 0
total_timesteps: 200000
wall_seconds: 425.8
