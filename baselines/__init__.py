"""Runnable scripts: the paper's trial, Table I / Fig. 5, evaluation and training."""
