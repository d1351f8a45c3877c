"""Stage 5, outputs: tables, figures, the design report and the benchmark."""
