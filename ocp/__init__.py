"""The study layer: the optimal-control problem, its transcription, solving, verification,
comparisons, and the figures and command-line subcommands built on top of models/."""
