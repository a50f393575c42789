"""Learning from logs: log sets, the paper's analysis (Table I, Figs 6-7) and
the neural predictors in `nn/` (torch for training, NumPy for online inference).

Imports the shared top-level modules only; never the plant, control or sim.
"""
