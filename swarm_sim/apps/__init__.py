"""What users run, over the learning and task layers.

fly       a scenario from user choices, any controller, one batched flight program, a summary
training  `swarm-sim train` around learn.trainer: the run folder's Rerun recordings
record    Rerun recordings of flights and training runs from plain arrays
video     `fly --video`: a top-down animation (.mp4 or .gif) from plain arrays
paths_plot `fly --plot`: one figure of every path, start, goal and collision
palette   the colours every picture of a flight shares
viewer    `view`: the Rerun viewer as a child process on free (or given) local ports, ended on every way out
bench     simulation throughput, MJX against MuJoCo C
"""
