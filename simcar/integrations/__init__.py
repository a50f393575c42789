"""Field-tool integrations: plug-in compensators, MCAP export, a Gymnasium environment, the live GUI."""
