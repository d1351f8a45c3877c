"""Stage 6, outputs: the renderers of the studies (text, Markdown, HTML, JSON, figures),
the design report, the exported C, the explorer window and the benchmark."""
