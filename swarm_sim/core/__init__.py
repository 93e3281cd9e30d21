"""What every layer uses and that depends on no layer: the user-error type, array aliases, atomic file writing, signal
handling, the size limits, the registry of algorithm and controller names, phase timing and the compile options.

  errors      UserError: a mistake the user can fix (one line, exit 2)
  types       array and policy aliases
  io_utils    atomic files and folders, JSON of NumPy values
  interrupts  SIGINT/SIGTERM as exceptions raised where it is safe
  limits      the largest sizes and ranges every command accepts
  registry    algorithm and controller names -> their builders and configs
  phases      wall time per phase of a command (`--json`'s phases_s)
  compiling   jit options for programs that run many times
"""
