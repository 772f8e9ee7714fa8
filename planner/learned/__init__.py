"""What the learned planners share, whatever their network (planner.ptrnet, planner.pomo).

``params``: the parameters every learned planner takes (no torch, so listing planners is fast);
``symmetry``: the cube's 48 symmetries; ``planner``: a planner that keeps the best of the tours
a network proposes; ``config``: training configurations from TOML and the command line;
``training``: a training run's device, whole-file writes, CSV log and its plot, and the seeded
validation set with its LKH reference; ``weights``: which model file a planner runs, by SHA-256
(the file hashed, not loaded), so a run record names it; ``file_cache``: a model file read once
per path and modification time.
"""
