"""What every output shares: the JSON writer, atomic file writes, figures, Markdown table cells, and each
comparison run's name and colour. Imports the top-level shared modules (errors) only."""
