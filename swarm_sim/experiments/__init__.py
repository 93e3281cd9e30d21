"""The experiment matrix behind `swarm-sim eval`: specs, the runner, transfer flights, tables, report and plots.

  matrix      presets, flags and the matrix as training runs and transfer cells (no JAX)
  provenance  machine, code version and compilation cache
  runner      training the matrix's runs into a results folder (--shard, --resume)
  flights     the reference controllers and the transfer flights
  tables      every table as data, from the raw numbers
  report      the Markdown report and the headline
  plots       training curves, static against dynamic graph, hops, transfer; each run folder's curve.png (a hook)
  command     `swarm-sim eval`: its arguments and the whole run

The results folder:
  report.md            Markdown report: machine, command, seeds, wall time per part, tables, plots
  results.json         every raw number: run summaries, training curves, reference rows, each flight, the tables
  *.png                training curves, static against dynamic graph, hops, transfer
  runs/<id>/           one folder per training run, every algorithm through learn/trainer.py (the same files and
                       metrics.jsonl rows), plus record.json once the run is done (what --resume reuses)

Every table cell is computed from those raw numbers and written to results.json as data before the Markdown is
rendered from it, so the report and the JSON agree by construction (tests/integration/test_eval.py parses the Markdown and
checks it against the JSON and the raw numbers). All randomness comes from the seeds the report lists. Heavy
imports (JAX, NumPy, matplotlib) happen inside functions: the CLI imports `matrix` and `command` to build its
parser, and `swarm-sim --help` must stay instant.

Cost on the CPU is mostly XLA compilation (~10-20 s per distinct program), so the matrix is arranged to compile
few programs: runs that differ only in their seed share one compiled update; every flight at one swarm size runs
in one program per controller family (goto is the reactive controller with its avoidance gain at 0; GCN policies
with fewer hops fly with their extra taps zeroed, which is the same function), each flight stops at its own
length inside that program, and JAX's persistent compilation cache lets later runs reuse earlier compilations.
"""
