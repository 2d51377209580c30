num_timesteps: 800768
resumed_from: 0
resumes: 0
total_timesteps: 800000
wall_seconds: 1953.3
