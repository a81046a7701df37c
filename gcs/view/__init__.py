"""What people see: the live page and replay, the animation, the paper's figures, the
terminal progress line, what `formation check` prints and the results table of a run."""
