"""Field-tool integrations: importing real drive-by-wire bags, exporting models for a car."""
