"""Types: the typed config, the sampled batch, and the shape-free hyper-parameters a grid may trace."""
