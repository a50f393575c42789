"""Field-tool integrations: exports, environments, plug-ins, distributed backends."""
