"""Learning the future steering error e(t + tau): datasets, networks, vectorised
ensemble training, artifacts, and a NumPy online predictor.

Only the training and evaluation paths import torch; `simcar.learn.nn.infer` and
`simcar.learn.nn.artifact` run on NumPy alone so the control loop never loads torch.
"""
