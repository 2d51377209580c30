num_timesteps: 400384
resumed_from: 0
resumes: 0
total_timesteps: 400000
wall_seconds: 580.0
