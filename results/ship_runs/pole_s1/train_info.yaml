num_timesteps: 400384
resumed_from: 118784
resumes: 1
total_timesteps: 400000
wall_seconds: 2032.8
